"""The suite's policies sample on the TorchScript trace unless ACPL_BACKEND says otherwise.

``auto`` means ONNX Runtime where the extra is installed, and every test policy that samples would
then export a graph (2-5 s each; about 3.5 minutes of the suite, session 29). The trace gives the
same actions as the module; ONNX Runtime itself is tested by name (tests/test_backend.py, the
backend test in tests/test_policy.py, tests/test_benchmarks.py), and ``auto``'s choice with the
variable cleared."""

import os

os.environ.setdefault("ACPL_BACKEND", "jit")
