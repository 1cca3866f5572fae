import os
import stat

from reclaim.io._atomic import atomic_write


def test_atomic_files_get_the_usual_mode(tmp_path):
    p = atomic_write(tmp_path / "a.json", "{}")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask
