"""retain_freed_memory: glibc's settings taken (in a child process, so this one keeps its allocator)."""

import subprocess
import sys

import pytest

CHILD = """
import sys
import numpy as np
from reclaim.memory import retain_freed_memory
from reclaim.synth import render_scene
before = render_scene(np.random.default_rng(5), size=(346, 247), cloud=False)[0].rgb
took = retain_freed_memory()
assert retain_freed_memory() is took  # once per process
after = render_scene(np.random.default_rng(5), size=(346, 247), cloud=False)[0].rgb
assert np.array_equal(before, after)  # where memory comes from changes no byte
print(took)
"""


def _child(env_value: str | None) -> str:
    import os

    env = dict(os.environ)
    env.pop("RECLAIM_RETAIN_MEMORY", None)
    if env_value is not None:
        env["RECLAIM_RETAIN_MEMORY"] = env_value
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_glibc_takes_the_settings_and_the_renders_stay_the_same():
    import platform

    if platform.libc_ver()[0] != "glibc":
        pytest.skip("not glibc")
    assert _child(None) == "True"


def test_the_environment_can_switch_it_off():
    assert _child("0") == "False"
