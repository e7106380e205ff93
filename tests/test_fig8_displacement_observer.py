"""Fig. 8's rows with the displacement form of the energy observer (``observer = "displacement"``).

The one-sample floor of the observer is the paper's observer's (sec. 4.1, eq. 11): with the
displacement form eq. 11's switch still reads the power from the lagging omega_hat, so E may stay
below 0 for several samples while the operator is passive. On the soft-hand bench
(analyses/softhand_bench.toml, whose paper-observer run lets the operator gain 2.4 mJ):
(a) with the displacement observer `stabkit validate` marks the floor row not applicable, names the
    field, and the operator's passivity row agrees (the simulation's exact ledger);
(b) with the paper's observer the floor row is still judged.
"""
import dataclasses
from pathlib import Path

from stabkit.spec import load_spec
from stabkit.validation.run import validate

SRC = Path(__file__).resolve().parents[1] / "analyses" / "softhand_bench.toml"


def _rows(tmp_path, observer):
    text = SRC.read_text()
    old = '[controllers.energy-bounding]\ntype = "energy-bounding"          # eq. 11-12\n'
    assert old in text
    path = tmp_path / f"soft_{observer}.toml"
    path.write_text(text.replace(old, old + f'observer = "{observer}"\n'))
    spec = load_spec(path)
    keep = {n: s for n, s in spec.scenarios.items() if n in ("energy-bounding", "power-sharing")}
    spec = dataclasses.replace(spec, scenarios=keep)
    return {v.name: v for v in validate(spec).verdicts}


def test_displacement_observer_rows(tmp_path):
    rows = _rows(tmp_path, "displacement")
    floor = next(v for n, v in rows.items() if n.startswith("energy-bounding observer never below"))
    assert floor.status == "not_applicable" and '`observer = "displacement"`' in floor.reason
    passive = rows["energy bounding keeps the operator passive on the active spring"]
    assert passive.status == "agree", passive.measured


def test_paper_observer_floor_is_judged(tmp_path):
    rows = _rows(tmp_path, "paper")
    floor = next(v for n, v in rows.items() if n.startswith("energy-bounding observer never below"))
    assert floor.status in ("agree", "disagree")
    assert rows["energy bounding keeps the operator passive on the active spring"].status == "disagree"
