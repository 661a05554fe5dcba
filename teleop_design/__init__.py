"""teleop-design: design the controller of a force-reflecting teleoperator.

Linear models of master and slave (:mod:`teleop_design.models`) feed analyses
(:mod:`teleop_design.analysis`) that choose the gains Kp, Kf and Kd. Everything is SI.
"""

import os as _os
import sys as _sys

if "numpy" not in _sys.modules:
    # Every matrix here is small (at most a few hundred rows): BLAS threads only add overhead,
    # and on a busy 2-core machine they make small eigenvalue calls tens of times slower. Only
    # when teleop-design is the first to load numpy, and never over an explicit setting.
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

try:
    from .errors import ModelError, ParameterError, ProblemFileError, RequestError, TeleopError
except (KeyboardInterrupt, ImportError) as _exc:  # Ctrl-C as the command starts: 130
    from .errors import interrupted_while_loading, is_interrupt

    if is_interrupt(_exc):
        interrupted_while_loading()
    raise

# The public API, loaded on first use (numpy and scipy take most of a second: the command
# starts at once, and Ctrl-C while it loads is an interruption). Name -> module.
_API = {
    # parameters
    "PARAM_INFO": ".params", "PRESETS": ".params", "Params": ".params", "preset": ".params",
    # models
    "Affine": ".models", "Channel": ".models", "ClosedLoop": ".models", "Effector": ".models",
    "System": ".models", "Teleoperator": ".models", "as_loop": ".models",
    "Device": ".models", "Ports": ".models", "StateSpaceDevice": ".models",
    "Table1Device": ".models", "DigitalController": ".models", "SampledLoop": ".models",
    # problem files
    "Problem": ".problem_file", "load_problem": ".problem_file",
    "parse_design": ".problem_file", "parse_problem": ".problem_file",
    "problem_from_dict": ".problem_file",
    # design problems and their results
    "Constraints": ".synthesis.spec", "DesignSpec": ".synthesis.spec", "Scenario": ".synthesis.spec",
    "Variable": ".synthesis.spec", "SamplePeriod": ".synthesis.spec",
    "Front": ".synthesis.result", "FrontPoint": ".synthesis.result", "FrontStatus": ".synthesis.result",
    "Evaluation": ".synthesis.result",
    "DesignResult": ".synthesis.api", "design": ".synthesis.api",
    "pareto_front": ".synthesis.front", "evaluate": ".synthesis.evaluate",
    "Recommendation": ".synthesis.recommend", "recommend": ".synthesis.recommend",
    "Verification": ".synthesis.verification", "verify": ".synthesis.verification",
    "StudyResult": ".synthesis.study", "study": ".synthesis.study",
    # analyses
    "spectrum": ".analysis.poles", "damping": ".analysis.poles",
    "path_along": ".analysis.path", "root_locus": ".analysis.locus",
    "crossings": ".analysis.crossings", "stability_limits": ".analysis.crossings",
    "criteria": ".analysis.criteria", "intersystem_stiffness": ".analysis.criteria",
    "free_space_impedance": ".analysis.criteria", "static_contact": ".analysis.criteria",
    "force_bandwidth": ".analysis.criteria", "contact_range": ".analysis.criteria",
    "hybrid_response": ".analysis.twoport", "llewellyn": ".analysis.twoport",
    "port_passivity": ".analysis.sampled.passivity",
    "margins": ".analysis.margins", "gain_margins": ".analysis.margins",
    "common_gain_margin": ".analysis.margins",
    "characteristic_roots": ".analysis.delay", "delay_spectrum": ".analysis.delay",
    "delay_margin": ".analysis.delay", "delay_limits": ".analysis.delay",
    "delay_locus": ".analysis.delay",
    "max_decay_rate": ".analysis.lmi", "hinf_norm": ".analysis.lmi",
    "positive_real": ".analysis.lmi", "delay_lk_bound": ".analysis.lmi",
    "simulate": ".analysis.simulate",
}


def __getattr__(name: str) -> object:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(module, __name__), name)
    globals()[name] = value  # once loaded, an ordinary attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


__version__ = "0.1.0"

__all__ = [
    "ModelError", "ParameterError", "ProblemFileError", "RequestError", "TeleopError",
    *_API,
]
