"""Parameter studies: study files, designs, a resumable runner, figures and tables."""

from condyle.study.designs import Design, make_design
from condyle.study.report import plot_study, summary_table
from condyle.study.runner import StudyResult, load_results, run_study, study_status
from condyle.study.spec import DESIGNS, StudyError, StudySpec, load_study, study_from_dict

__all__ = [
    "DESIGNS",
    "Design",
    "StudyError",
    "StudyResult",
    "StudySpec",
    "load_results",
    "load_study",
    "make_design",
    "plot_study",
    "run_study",
    "study_from_dict",
    "study_status",
    "summary_table",
]
