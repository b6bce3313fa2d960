"""Control-engineering analysis of robot plant FMUs with python-control and scipy.

``lvca analyze`` (:func:`analysis.cli.main`) treats any plant FMU as a black box:
it drives it through a robot's port mapping (the orchestrator's own stepping
code, so unit scales are those of a run), identifies the v and omega loops as
low-order transfer functions, measures saturation, step metrics, bandwidth, the
deceleration limit, the lag distance and the braking model (stopping path and time
while turning, creep, the loop's delay), and judges each robot's safety radius.
Where the FMU declares the parameters of docs/plant.md, the white-box PID +
unicycle models are built too, as a cross-check. See docs/analysis.md.

Black box, in the order the modules depend on each other:

* :mod:`analysis.drive`: driving the FMU through its ports (the one FMI driver of the analysis,
  :mod:`orchestrator.avoidance.measure.drive`, below it because ``filter.braking = "auto"`` needs it);
* :mod:`analysis.identify`: fitting low-order transfer functions (exact ZOH);
* :mod:`analysis.blackbox`: the experiments and measures of one loop;
* :mod:`analysis.braking`: the braking model (:mod:`orchestrator.avoidance.measure`'s names, with
  ``load_braking`` and ``auto_braking``, which the filter's run set-up calls there);
* :mod:`analysis.fleet`: the distinct plant cases of a scenario, or of ``--fmu --ports``;
* :mod:`analysis.crosscheck`: the white-box models beside the identified ones;
* :mod:`analysis.safety`: one plant case analysed, and each robot's verdict;
* :mod:`analysis.fleet_report`: ``report.md``, ``analysis.json`` and the figures;
* :mod:`analysis.cli`: the command line.

White box (docs/plant.md's PID + unicycle, for FMUs with its parameters):

* :mod:`analysis.parameters`: the FMU's start values with overrides applied;
* :mod:`analysis.linear`: the loop models (python-control) and their metrics;
* :mod:`analysis.plant_fmu`: the runs with the torque outputs, through :mod:`analysis.drive`;
* :mod:`analysis.target`: the plant under analysis, from an FMU or a scenario robot;
* :mod:`analysis.checks`: small-signal check, lag distance, LVCA approach, margin;
* :mod:`analysis.report`: the white-box report (``lvca analyze --white-box-report``).

Nothing in ``lvca`` or ``orchestrator`` imports this package but the command line
(``orchestrator.cli``, for ``lvca analyze`` and ``lvca study report``; tests/test_floors.py).
"""
from .errors import AnalysisError

__all__ = ["AnalysisError"]
