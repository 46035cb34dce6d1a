"""One teapot push from a start, logged: the handle's turn from facing the robot, the arm joint nearest its
limit and its margin, the tool's yaw and position every step; then the demonstrator from the same start.

Usage (session 25): MUJOCO_GL=egl python push_1010.py CHECKPOINT 1010 ood
"""
import numpy as np, sys
from acpl.sim.env import TeaEnv
from acpl.policy import load as load_policy
from acpl.runtime import run_policy
from acpl.sim.demo import make_demonstrator
from acpl.geometry import yaw_of
ck = sys.argv[1]; seed = int(sys.argv[2]); split = sys.argv[3] if len(sys.argv) > 3 else "ood"
env = TeaEnv("rotate-grasp-teapot", split)
obs, _ = env.reset(seed=seed)
T = env.world.object_pose("teapot")
print("teapot xy", T[:2, 3].round(3), "dist", np.linalg.norm(T[:2, 3]).round(3), "handle error deg", np.rad2deg(env.task.handle_error(env.world)).round(1))
m = env.world.model
r = env.world.robot
from acpl.sim.robot import ARM_JOINTS
jids = [m.joint(j).id for j in ARM_JOINTS]
rng = np.array([m.jnt_range[j] for j in jids])
log = []
def on_step(e):
    q = np.array([e.world.data.qpos[m.jnt_qposadr[j]] for j in jids])
    margin = np.minimum(q - rng[:, 0], rng[:, 1] - q)
    tool = e.world.robot.tool_pose()
    log.append((e.steps, np.rad2deg(e.task.handle_error(e.world)), int(np.argmin(margin)) + 1, np.rad2deg(margin.min()), np.rad2deg(yaw_of(tool[:3, :3])), tool[:3, 3].copy()))
pol = load_policy(ck)
res = run_policy(env, pol, seed=seed, reset=False, on_step=on_step)
print("policy:", res.outcome)
for row in log[::6] + [log[-1]]:
    print(f"step {row[0]:3d} handle {row[1]:6.1f} nearest-limit joint {row[2]} margin {row[3]:6.1f} deg tool yaw {row[4]:7.1f} tool {row[5].round(3)}")
# the demonstrator from the same start
env2 = TeaEnv("rotate-grasp-teapot", split); env2.reset(seed=seed)
d = make_demonstrator(env2.task, env2.world, seed)
mins = []
for Tc, g in d.run():
    env2.step_pose(Tc, g)
    q = np.array([env2.world.data.qpos[m.jnt_qposadr[j]] for j in jids])
    mins.append((np.rad2deg(np.minimum(q - rng[:, 0], rng[:, 1] - q)).min(), np.rad2deg(yaw_of(env2.world.robot.tool_pose()[:3, :3]))))
print("demonstrator: flip", d.flip, "success", env2.task.success(env2.world, env2.memo), "min joint margin deg", round(min(m_ for m_, _ in mins), 1), "tool yaw range", round(min(y for _, y in mins), 1), round(max(y for _, y in mins), 1))
