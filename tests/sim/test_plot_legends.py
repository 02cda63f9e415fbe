"""Plots that explain themselves: a legend entry for every marker, and how many episodes
of how many a figure shows."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from xain_verify import load_schema
from xain_verify.sim import load_scenario
from xain_verify.sim.metrics import Trajectory


@pytest.fixture
def captured(monkeypatch):
    """The figures the plotting functions save, instead of PNG files."""
    figures = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: figures.append(self))
    monkeypatch.setattr("xain_verify.sim._render.atomic_write_bytes", lambda *a: None)
    return figures


def _traj(seed, event, n=30):
    x = np.linspace(0, 3, n + 1)
    poses = np.column_stack([x, 0.3 * np.sin(x), np.zeros_like(x)])
    return Trajectory(
        actions=np.full(n, 2), rewards=np.zeros(n), event=event, poses=poses,
        goal=np.array([3.5, 0.0]), seed=seed,
    )  # fmt: skip


def _legend(fig) -> list[str]:
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()]


def test_every_marker_has_a_legend_entry_and_the_title_counts(captured, tmp_path):
    from xain_verify.sim._render import MAX_PANELS, plot_trajectories

    scenario = load_scenario("stage3")
    rng = np.random.default_rng(0)
    layouts = [scenario.sample(rng) for _ in range(12)]
    trajs = [_traj(k, ["goal", "collision", "timeout"][k % 3]) for k in range(12)]
    plot_trajectories(
        tmp_path / "x.png", scenario=scenario, layouts=layouts, trajectories=trajs,
        schema=load_schema("crowdnav"),
    )  # fmt: skip
    (fig,) = captured
    labels = _legend(fig)
    for entry in ("start", "goal", "obstacle", "path: goal", "path: collision", "path: timeout"):
        assert entry in labels, labels
    assert f"{MAX_PANELS} of 12 episodes shown" in fig._suptitle.get_text()


def test_replay_plot_draws_footprint_and_heading(captured, tmp_path):
    from xain_verify.sim._render import plot_trajectories

    scenario = load_scenario("stage3")
    layout = scenario.sample(np.random.default_rng(0))
    plot_trajectories(
        tmp_path / "x.png", scenario=scenario, layouts=[layout], trajectories=[_traj(0, "timeout", 5)],
        schema=load_schema("crowdnav"), footprints=True, highlight=[0],
    )  # fmt: skip
    (fig,) = captured
    labels = _legend(fig)
    assert "footprint and heading, every step" in labels
    assert "step with the forbidden action" in labels
    ax = fig.axes[0]
    assert len([p for p in ax.patches if p.get_width() > 0.3]) >= 6  # a footprint per pose
    assert len(ax.texts) == 6  # a heading arrow per pose
    assert "all 1 episode shown" in fig._suptitle.get_text()
