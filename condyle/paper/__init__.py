"""The paper's study end to end: meshes -> condyles -> knee model -> stance kinematics vs
in-vivo data -> ten-parameter study -> meniscus displacements -> calibration -> report.

``condyle run studies/paper.toml`` runs :func:`run_paper_study`. One module per part:

- :mod:`condyle.paper.config`: the study file, validated completely before any work;
- :mod:`condyle.paper.gait`: the in-vivo reference (Gray et al. 2019) and the metrics;
- :mod:`condyle.paper.stages`: one function per stage (geometry, stance, uncertainty,
  OAT, meniscus, calibration), each writing its tables and figures;
- :mod:`condyle.paper.cache`: the one cache of stage results (keys include the code
  version, so a second run reuses what this version already computed);
- :mod:`condyle.paper.report`: the report, one function per section;
- :mod:`condyle.paper.run`: the orchestrator.
"""

from condyle.paper.config import PaperConfig, PaperStudyError, load_paper_config
from condyle.paper.gait import load_gait
from condyle.paper.run import run_paper_study

__all__ = [
    "PaperConfig",
    "PaperStudyError",
    "load_gait",
    "load_paper_config",
    "run_paper_study",
]
