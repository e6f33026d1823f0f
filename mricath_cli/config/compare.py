"""The ``compare`` and ``report`` configs (issue 5): the compared models, the figures, the uncertainty
options, :class:`CompareConfig` and :class:`ReportConfig`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field

from .base import PositiveFloat, Strict
from .catheter import CatheterConfig
from .model import ModelConfig
from .simulate import ContactConfig, SolverConfig


# ---------------------------------------------------------------------------------------
# compare and report (issue 5)
# ---------------------------------------------------------------------------------------
class CompareModelConfig(Strict):
    """One model of a comparison: a label and a model (uniform nR, params file or rod)."""

    label: str = Field(description="Label in tables and figures, e.g. 3R, 3R* (paper).")
    model: ModelConfig = Field(description="The model.")
    color: str | None = Field(None, description="Matplotlib colour for figures (default: the paper's red/blue/yellow/green, then others).")


class CompareFiguresConfig(Strict):
    """Figures of ``compare`` (paper Figs. 4–6)."""

    time_indices: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [5, 11], description="Time indices drawn over the raw images (Fig. 6).")
    frames_dir: Path | None = Field(None, description="Directory of the experiment's raw frames (for the Fig. 6 overlays).")
    rig: Path | None = Field(None, description="rig.h5 from reconstruct (camera, mirror and registration) for the overlays.")
    enabled: bool = Field(True, description="Write figures.")


class CompareUncertaintyConfig(Strict):
    """Bootstrap over frames and paired sign-flip tests of the comparison metrics."""

    bootstrap: Annotated[int, Field(ge=100, le=100_000)] = Field(2000, description="Bootstrap resamples of the frames.")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Seed of the resamples and of the Monte Carlo sign flips (> 16 frames).")
    level: Annotated[float, Field(gt=0.5, lt=1.0)] = Field(0.95, description="Confidence level of the intervals.")
    tip_uncertainty_mm: PositiveFloat | None = Field(None, description="The measurement's tip-error bound u (mm): "
                                                     "widens each model's mean-error interval (clipped at 0); null: "
                                                     "from the shape set's per-point covariance (never below 0.06 mm), else 0.06 mm.")
    margin_mm: PositiveFloat | None = Field(None, description="Practical margin (mm): a ranking is significant only "
                                            "when the interval of the mean difference lies beyond ±margin; null: 2u.")


class CompareConfig(Strict):
    """``mricath compare``: models against measured shapes under the same currents (paper Sec. V-C)."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (path) or inline.")
    measured: Path = Field(description="Measured shape set (from reconstruct, or any shape set with currents).")
    models: list[CompareModelConfig] = Field(min_length=1, description="Models to compare.")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Solver settings for the PRB models.")
    figures: CompareFiguresConfig = Field(default_factory=CompareFiguresConfig, description="Figures.")
    csv: Path | None = Field(None, description="Tidy CSV of the metrics (default: next to the artifact, .csv).")
    uncertainty: CompareUncertaintyConfig = Field(default_factory=CompareUncertaintyConfig,
                                                  description="Intervals of the metrics and paired tests between models.")
    contact: ContactConfig | None = Field(None, description="Tip contact: every model is simulated against this surface; "
                                          "with contact/normal_force_n in the measured set (e.g. a rod simulated with "
                                          "the same contact) each model's contact-force error is reported.")
    paper_solve_time_s: dict[str, float] = Field(default_factory=lambda: {"3R": 0.2093, "6R": 0.5761, "9R": 1.1957, "3R*": 0.2500},
                                                 description="The paper's average inverse-kinematics times (MATLAB) by label, shown only on the paper's prototype and only for the paper's models (nR: uniform n joints; 3R*: a 3-joint params file).")


class ReportConfig(Strict):
    """``mricath report``: one Markdown + HTML report of a run (tables, figures, provenance)."""

    title: str = Field("mricath report", description="Report title.")
    compare: Path | None = Field(None, description="compare.h5.")
    calibrate: list[Path] = Field(default_factory=list, description="params.h5 files from calibrate.")
    actuate: Path | None = Field(None, description="actuate.h5.")
    measured: Path | None = Field(None, description="Measured shape set (reconstruction summary).")
    identify: Path | None = Field(None, description="identified.h5 from identify (physical parameters with intervals, "
                                  "next to their truth when known).")
    workspace: list[Path] = Field(default_factory=list, description="workspace.h5 files from workspace (reachable set, "
                                  "manipulability, coil heating with the winding's worked example).")
    dynamics: Path | None = Field(None, description="A shape set from simulate with dynamics: (modes, step response, "
                                  "settling time; docs/dynamics.md).")
    control: Path | None = Field(None, description="control.h5 from control (closed against open loop).")
    control_study: Path | None = Field(None, description="control_study.csv of make control-study (its map "
                                       "control_study.png beside it).")
    extra_figures: list[Path] = Field(default_factory=list, description="More figures to include.")

