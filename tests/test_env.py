"""No tests: tests/test_outline.py and tests/test_rendering.py import ``_pose`` from here. The
BallChase tests are test_env_api.py, test_env_camera.py, test_env_display.py,
test_env_resources.py and test_env_windows.py."""
from test_env_windows import _pose  # noqa: F401
