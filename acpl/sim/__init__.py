"""MuJoCo tea-serving world: robot, objects, sub-tasks, scripted demonstrator, gymnasium env."""
