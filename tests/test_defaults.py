"""One source of every default: a scene key that stands for a library parameter has that parameter's default, so
a scene and the Python call mean the same (issue 29). The pairs are listed here, independently of how the scene
schemas are written; a schema default typed by hand that drifts from the library fails."""

import dataclasses
import importlib
import inspect

import pytest

from tensfem.bloch import dispersion, q_path
from tensfem.dynamics import Recorder, simulate
from tensfem.laws import TabulatedLaw
from tensfem.modal import modes, path_modes
from tensfem.scene import model as S
from tensfem.scene.registry import BUILDERS, REGULARISATION
from tensfem.statics import ArcLength, Controller, trace_path
from tensfem.studies.cases import prism_law
from tensfem.studies.reference import CHAIN_DISC_MASS_KG

# the builder modules (tensfem.builders re-exports functions under the same names)
beam3d, chain, prism, strip2d, two_string, von_mises = (
    importlib.import_module(f"tensfem.builders.{m}") for m in ("beam3d", "chain", "prism", "strip2d", "two_string",
                                                               "von_mises"))


def library_default(obj, name):
    """The default of parameter ``name`` of a function, or of field ``name`` of a dataclass."""
    if dataclasses.is_dataclass(obj):
        f = {f.name: f for f in dataclasses.fields(obj)}[name]
        assert f.default is not dataclasses.MISSING, f"{obj.__name__}.{name} has no default"
        return f.default
    p = inspect.signature(obj).parameters[name]
    assert p.default is not inspect.Parameter.empty, f"{obj.__name__}({name}) has no default"
    return p.default


PAIRS = [  # (scene spec, scene key, library object, its parameter)
    (S.INTEGRATOR_SCHEMA, "method", simulate, "integrator"),
    (S.INTEGRATOR_SCHEMA, "safety", simulate, "safety"),
    (S.INTEGRATOR_SCHEMA, "allow_unstable", simulate, "allow_unstable"),
    (S.INTEGRATOR_SCHEMA, "max_drift", simulate, "max_drift"),
    (S.INTEGRATOR_SCHEMA, "backend", simulate, "backend"),
    (S.INTEGRATOR_SCHEMA, "check_every", simulate, "check_every"),
    (S.INTEGRATOR_SCHEMA, "max_steps", simulate, "max_steps"),
    (S.DYNAMIC_OUTPUT_SCHEMA, "every", Recorder, "every"),
    (S.CONTROLLER_SCHEMA, "target_iterations", Controller, "target_iterations"),
    (S.CONTROLLER_SCHEMA, "max_iterations", Controller, "max_iterations"),
    (S.CONTROLLER_SCHEMA, "variant", ArcLength, "variant"),
    (S.CONTROLLER_SCHEMA, "psi", ArcLength, "psi"),
    (S.STOP_SCHEMA, "max_steps", trace_path, "max_steps"),
    (S.SOLVER_SCHEMA, "linear", trace_path, "solver"),
    (S.SOLVER_SCHEMA, "rtol", trace_path, "rtol"),
    (S.SOLVER_SCHEMA, "stability", trace_path, "stability"),
    (S.SOLVER_SCHEMA, "branch_switch", trace_path, "branch_switch"),
    (S.SOLVER_SCHEMA, "locate_events", trace_path, "locate_events"),
    (S.SOLVER_SCHEMA, "backend", trace_path, "backend"),
    (REGULARISATION, "eps_cut", TabulatedLaw, "eps_cut"),
    (REGULARISATION, "regularization", TabulatedLaw, "regularization"),
    (REGULARISATION, "lock_factor", TabulatedLaw, "lock_factor"),
    (REGULARISATION, "min_slope_factor", TabulatedLaw, "min_slope_factor"),
    (S.ANALYSIS_SCHEMA, "chain_mass", chain.chain, "disc_mass"),
    (S.MODAL_SCHEMA, "n_modes", modes, "n_modes"),
    (S.MODAL_SCHEMA, "mass", modes, "mass"),
    (S.MODAL_SCHEMA, "method", modes, "method"),
    (S.MODAL_SCHEMA, "every", path_modes, "every"),
    (S.DISPERSION_SCHEMA, "n_q", q_path, "n_q"),
    (S.DISPERSION_SCHEMA, "mass", dispersion, "mass"),
]
BUILDER_FUNCTIONS = {"prism": prism.prism, "two_string": two_string.two_string, "von_mises": von_mises.von_mises,
                     "chain": chain.chain, "strip2d": strip2d.strip2d, "beam3d": beam3d.beam3d}


@pytest.mark.parametrize(("spec", "key", "obj", "name"), PAIRS, ids=[f"{k}-{n}" for _, k, _, n in PAIRS])
def test_scene_default_is_the_librarys(spec, key, obj, name):
    assert spec[key][1] == library_default(obj, name)


def test_tabulated_law_defaults_reach_the_prism_law_and_the_regularisation_spec():
    """prism_law forwards TabulatedLaw's regularisation defaults; "none" in a scene is lock_strain = None."""
    for name in ("eps_cut", "regularization", "lock_factor", "min_slope_factor", "lock_strain"):
        assert library_default(prism_law, name) == library_default(TabulatedLaw, name)
    assert REGULARISATION["lock_strain"][1] == "none" and library_default(TabulatedLaw, "lock_strain") is None


def test_every_builder_parameter_default_is_the_builders():
    """A builder's scene parameters with a default have the builder function's default (an optional key left out
    of a scene is the builder's None)."""
    assert set(BUILDERS) == set(BUILDER_FUNCTIONS)
    for bname, spec in BUILDERS.items():
        params = inspect.signature(BUILDER_FUNCTIONS[bname]).parameters
        for key, (_, default, _) in spec.params.items():
            if key in params and params[key].default is not inspect.Parameter.empty and default is not None:
                expected = params[key].default
                assert (default is S.OPTIONAL and expected is None) or default == expected, f"{bname}.{key}"


def test_the_papers_disc_mass_is_typed_once():
    assert library_default(chain.chain, "disc_mass") == CHAIN_DISC_MASS_KG == chain.PAPER_DISC_MASS_KG


def test_the_defaults_are_the_accurate_scheme_on_the_auto_backend():
    """The default a user gets from Python and from a scene: PEFRL (fourth order) on the fastest backend that runs
    the model's own laws (a law the kernel does not implement falls back to numpy: test_laws)."""
    assert library_default(simulate, "integrator") == "pefrl" and library_default(simulate, "backend") == "auto"
