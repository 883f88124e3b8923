"""`magran ensemble`: a small seeded disorder ensemble is reproducible and writes its map."""
import json

from pipelines.cli import main


def test_small_ensemble_reproducible(tmp_path, capsys):
    scene = tmp_path / "e.toml"
    scene.write_text("""
[layout]
kind = "chain"
count = 12
diameter = "15.875 mm"
[loads]
F0 = "1 N"
[drive]
kind = "haversine"
frequency = "20 kHz"
amplitude = "1 nm"
direction = "x"
[simulate]
model = "linear"
duration = "3 ms"
damping_tau = "2.4 ms"
record_every = 8
[analysis]
variable = "velocity"
dof = "ux"
[analysis.dispersion_map]
f_max = "10 kHz"
[ensemble]
runs = 3
spread = "0.15 N"
seed = 7
workers = 1
""")
    runs = []
    for k in range(2):
        out = tmp_path / f"out{k}"
        assert main(["ensemble", str(scene), "--out", str(out)]) == 0
        assert (out / "ensemble_map.png").is_file()
        runs.append(json.loads((out / "ensemble.json").read_text()))
    assert runs[0]["runs"] == 3
    # same seed -> identical load draws (reproducible ensembles)
    a, b = (json.dumps({k: v for k, v in r.items() if "second" not in k}, sort_keys=True, default=str) for r in runs)
    assert a == b
    assert main(["ensemble", str(scene), "--out", str(tmp_path / "bad"), "--runs", "0"]) == 2
    assert "runs" in capsys.readouterr().err
