"""The README's Python example runs as written (docs that cannot rot)."""

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def python_blocks() -> dict[str, str]:
    """The README's Python examples by the section they are in."""
    text = README.read_text(encoding="utf-8")
    blocks = {}
    for section in re.split(r"^## ", text, flags=re.M)[1:]:
        title = section.splitlines()[0]
        found = re.findall(r"```python\n(.*?)```", section, flags=re.S)
        assert len(found) <= 1, f"section {title!r} has {len(found)} Python examples"
        if found:
            blocks[title] = found[0]
    return blocks


def run_block(title: str) -> str:
    blocks = python_blocks()
    assert title in blocks, f"no Python example in section {title!r}: {list(blocks)}"
    # Each example runs on its own, as a reader would paste it.
    exec(compile(blocks[title], f"{README} ({title})", "exec"), {})
    return blocks[title]


def test_readme_has_exactly_the_tested_python_examples():
    assert sorted(python_blocks()) == ["Python", "Stimulation patterns and safety"]


def test_readme_python_example_runs(capsys):
    run_block("Python")
    out = capsys.readouterr().out
    assert "most extended:" in out
    assert "quadriceps.max_isometric_force_N = -1" in out


def test_readme_safety_example_runs(capsys):
    run_block("Stimulation patterns and safety")
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "100.0 mA, 420.0 us on channel 0"
    # 20 Hz for 1.5 s; 40 mA reached in 10 mA steps and 300 µs in 100 µs steps (the
    # default per-pulse steps): three amplitude and two width events.
    assert out[1] == "30 pulses, amplitudes (mA): [10. 20. 30. 40. 40.]"
    assert out[2] == "events: {'amplitude_rate_limited': 3, 'width_rate_limited': 2}"
    assert out[3].startswith("device pattern: bad CRC")
    assert out[4] == "channel 0 ('quadriceps'), sample 0: amplitude 40 mA breaks the limit of 30 mA"
    assert len(out) == 5
