"""Stage learning resumes finished units after a kill, and never resumes a unit of other params."""

from types import SimpleNamespace

from stage_driver import load_driver


def _driver():
    return load_driver("learning")


def test_finished_units_are_reused_and_other_params_are_not(tmp_path):
    drv = _driver()
    calls = []

    def unit():
        calls.append(1)
        return {"x": [1.0, float("nan")]}

    ctx = SimpleNamespace(root=tmp_path, seed=0, section={"a": 1})
    first = drv.Checkpoints(ctx).run("curves/env/est", unit)
    again = drv.Checkpoints(ctx)  # a new process after a kill
    assert str(again.run("curves/env/est", unit)) == str(first)  # str: NaN equals itself there
    assert len(calls) == 1 and again.resumed == 1
    other = drv.Checkpoints(SimpleNamespace(root=tmp_path, seed=0, section={"a": 2}))
    other.run("curves/env/est", unit)
    assert len(calls) == 2 and other.resumed == 0
    other.clear()
    assert not (tmp_path / "data" / "learning" / "checkpoints").exists()
