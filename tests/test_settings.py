"""The full solver's settings object: defaults, changes by name, refusals."""

import pytest

from fvsolver.errors import InputError
from fvsolver.solvers.full import SolverSettings


def test_changes_by_name_make_a_new_frozen_object():
    s = SolverSettings()
    t = s.replace(tol=1e-10, sequence=False)
    assert (t.tol, t.sequence, s.tol, s.sequence) == (1e-10, False, 1e-8, True)
    with pytest.raises(AttributeError):
        t.tol = 1.0  # frozen


def test_an_unknown_setting_lists_the_allowed_ones():
    with pytest.raises(TypeError, match="unknown solver setting.*'tolerance'.*allowed.*'tol'"):
        SolverSettings().replace(tolerance=1e-9)


@pytest.mark.parametrize("bad", [dict(control="volume"), dict(tol=0.0), dict(max_iter=0),
                                 dict(dtau0=-1.0), dict(delta=-1e-6)])
def test_out_of_range_settings_are_refused(bad):
    with pytest.raises(InputError):
        SolverSettings(**bad)
