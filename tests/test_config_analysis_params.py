"""experiment.params that an analysis reads are checked with the schema, when the config is
built and before anything runs or is written (``config.check_analysis_params``): a bad chapter 5
layer convention stops the command with exit status 2, not after the simulation."""

import os
import subprocess
import sys

import pytest

from warpgran import config as C
from warpgran import registry
from warpgran.analysis.chapter5 import PROFILE_DEFAULTS
from warpgran.material import ParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _checked(overrides):
    C.check_schema(C.apply_scale(registry.compose("micropolar_profile", ["scale=ci", *overrides])))


def test_the_profiles_analysis_params_are_refused_with_their_key_and_allowed_values():
    _checked([])  # the experiment's own values pass at every scale it defines
    _checked(["scale=quick"])
    _checked(["experiment.params.layers=edges", "experiment.params.n_windows=3"])
    with pytest.raises(ParameterError, match=r"^experiment\.params\.layers = 'middle' is invalid: "
                                             r"allowed 'centred' or 'edges'$"):
        _checked(["experiment.params.layers=middle"])
    for bad in ("0", "-2", "2.5", "true", "five"):
        with pytest.raises(ParameterError, match=rf"^experiment\.params\.n_windows = \S+ is invalid: allowed range "
                                                 rf"is an integer >= 1"):
            _checked([f"experiment.params.n_windows={bad}"])
    # the same keys under another analysis are not the profiles' (that analysis ignores them)
    _checked(["experiment.analysis=generic", "experiment.params.layers=middle"])


def test_the_checked_params_are_the_analysis_own_with_defaults_it_allows():
    from warpgran.analysis import ANALYSES, _register_chapters

    _register_chapters()
    for analysis, refs in C.analysis_params().items():
        assert analysis in ANALYSES
    refs = C.analysis_params()["micropolar_profile"]
    assert set(refs) <= set(PROFILE_DEFAULTS)
    for name, ref in refs.items():
        assert ref.unit and ref.allowed and ref.meaning
        C.check_value(f"experiment.params.{name}", PROFILE_DEFAULTS[name], ref)


def test_a_bad_layer_convention_stops_the_command_before_the_run(tmp_path):
    run_dir = tmp_path / "runs" / "x"
    r = subprocess.run([sys.executable, "-m", "warpgran", "+experiment=micropolar_profile", "scale=ci",
                        "experiment.params.layers=middle", f"hydra.run.dir={run_dir}"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "experiment.params.layers = 'middle' is invalid: allowed 'centred' or 'edges'" in r.stderr + r.stdout
    assert not run_dir.exists()


def test_the_frictional_selection_is_checked_before_the_run():
    """The frictional flow's steady-part selection (section 4.3.3; presets and their keys) is
    refused when the config is built, naming the key; a valid preset and override pass."""
    def checked(overrides):
        C.check_schema(C.apply_scale(registry.compose("frictional_flow", ["scale=ci", *overrides])))

    checked([])
    checked(["experiment.params.selection=flowing", "experiment.params.e_range=[0.2,1.5]"])
    with pytest.raises(ParameterError, match=r"^experiment\.params\.selection = 'loose' is invalid: allowed "
                                             r"'thesis' or 'flowing'$"):
        checked(["experiment.params.selection=loose"])
    with pytest.raises(ParameterError, match=r"^experiment\.params\.width = -1 is invalid"):
        checked(["experiment.params.width=-1"])
