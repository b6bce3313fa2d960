"""``lvca analyze SCENARIO --haptic``: the stability of the haptic force loop under delay.

* :mod:`analysis.haptic.loop`: the linear loop, exact at the step h and continuous;
* :mod:`analysis.haptic.arms`: the arms (default, literature, hands off, user values, ranges);
* :mod:`analysis.haptic.setup`: a scenario robot's loop, delays and site;
* :mod:`analysis.haptic.analyse`: the figures of one robot, as haptic.json holds them;
* :mod:`analysis.haptic.report`: haptic.json, the report section and the figure;
* :mod:`analysis.haptic.cli`: the branch of ``lvca analyze`` (parsed by :mod:`analysis.cli`).

See docs/haptics.md.
"""
