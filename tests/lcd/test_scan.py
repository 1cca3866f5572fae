import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.lcd import Scan, read_scan, simulate_scan, write_scan


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def test_roundtrip_keeps_positions_readings_and_header(tmp_path):
    tv = simulate_scan(np.random.default_rng(11), width_mm=600, height_mm=380)
    s1, s2 = tv.scans["bottom-left"]
    for s in (s1, s2):
        p = write_scan(s, tmp_path / f"s{s.sensor}.csv")
        back = read_scan(p)
        assert back.sensor == s.sensor and back.corner == "bottom-left"
        np.testing.assert_allclose(back.x_mm, s.x_mm, atol=5e-4)
        np.testing.assert_allclose(back.y_mm, s.y_mm, atol=5e-4)
        np.testing.assert_allclose(back.distance_mm, s.distance_mm, atol=5e-4)
        assert back.meta["simulated"] == "reclaim.lcd.simulate"


def test_rows_are_ordered_by_step_and_empty_or_nan_is_no_echo(tmp_path):
    rows = [f"{i},{100 - i * 0.5:.1f},40.0,{'' if i == 3 else ('nan' if i == 4 else 250.0 + i)}"
            for i in range(12)]
    rows = rows[6:] + rows[:6]  # shuffled file order
    p = _write(tmp_path / "s.csv", "# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "\n".join(rows) + "\n")
    s = read_scan(p)
    assert s.x_mm[0] == 100.0 and s.x_mm[-1] == pytest.approx(94.5)
    assert np.isnan(s.distance_mm[3]) and np.isnan(s.distance_mm[4])
    assert s.distance_mm[5] == 255.0


def test_step_only_form_uses_the_header_path(tmp_path):
    body = "\n".join(f"{i},{250 - (i > 5) * 60}" for i in range(20))
    p = _write(tmp_path / "s.csv", "# sensor: 1\n# start_mm: 500, 700\n# step_mm: 0.5\n# direction: -y\n"
               "step,distance_mm\n" + body + "\n")
    s = read_scan(p)
    np.testing.assert_allclose(s.y_mm, 700 - 0.5 * np.arange(20))
    np.testing.assert_allclose(s.x_mm, 500.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("# sensor: 2\nstep,x_mm,y_mm\n" + "0,1,2\n" * 12, "distance_mm"),
        ("# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(5)), "at least 10"),
        ("# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(11))
         + "11,1,2,abc\n", r"line 14, column distance_mm: expected a number, found 'abc'"),
        ("# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(11))
         + "11,1,2\n", r"line 14: expected 4 columns"),
        ("# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},,2,3\n" for i in range(11)),
         r"line 3, column x_mm: expected a head position"),
        ("step,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(11)), "sensor: 1"),
        ("# sensor: 2\n# corner: left\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(11)),
         "top-right, bottom-left"),
        ("# sensor: 2\nstep,distance_mm\n" + "".join(f"{i},3\n" for i in range(11)), "start_mm, step_mm, direction"),
        ("# only a comment\n", "header line"),
    ],
)
def test_bad_files_name_file_line_and_column(tmp_path, text, match):
    p = _write(tmp_path / "bad.csv", text)
    with pytest.raises(InputError, match=match) as info:
        read_scan(p)
    assert str(p) in str(info.value)


def test_missing_file_and_wrong_sensor(tmp_path):
    with pytest.raises(InputError, match="scan file not found"):
        read_scan(tmp_path / "nope.csv")
    p = _write(tmp_path / "s.csv", "# sensor: 2\nstep,x_mm,y_mm,distance_mm\n" + "".join(f"{i},1,2,3\n" for i in range(11)))
    with pytest.raises(InputError, match="expected a scan of sensor 1"):
        read_scan(p, sensor=1)


def test_scan_validates_arrays():
    with pytest.raises(InputError, match="equal lengths"):
        Scan(sensor=1, x_mm=np.zeros(3), y_mm=np.zeros(4), distance_mm=np.zeros(3))
    with pytest.raises(InputError, match="expected 1 or 2"):
        Scan(sensor=3, x_mm=np.zeros(3), y_mm=np.zeros(3), distance_mm=np.zeros(3))
