"""A figure is rendered again only when what it shows changed (`validation.figures._save`)."""

from __future__ import annotations

from validation import figures


def _rows(err: float):
    return [{"route": "bvp", "knob": "nodes", "value": n, "wall_s": 0.1 * n, "error": err / n, "error_kind": "rms"}
            for n in (1, 2, 4)]


def test_an_unchanged_figure_is_not_rendered_again(tmp_path, monkeypatch):
    png = tmp_path / "cost.png"
    figures.plot_cost(png, _rows(1.0))
    first = png.read_bytes()
    renders = []
    real = figures.Figure.savefig
    monkeypatch.setattr(figures.Figure, "savefig", lambda self, *a, **k: (renders.append(1), real(self, *a, **k)))
    figures.plot_cost(png, _rows(1.0))  # the same data, labels and limits: kept as it is
    assert renders == [] and png.read_bytes() == first
    figures.plot_cost(png, _rows(2.0))  # other data: drawn again, its CSV rewritten
    assert renders == [1] and png.read_bytes() != first
    assert png.with_suffix(".csv").read_text().splitlines()[1] == "bvp,nodes,1,0.1,2.0,rms"
    png.with_name("cost.png.key").write_text("stale\n")  # a stale key: drawn again
    figures.plot_cost(png, _rows(2.0))
    assert renders == [1, 1]
    png.unlink()  # a missing PNG: drawn again
    figures.plot_cost(png, _rows(2.0))
    assert renders == [1, 1, 1] and png.exists()
