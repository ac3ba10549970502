"""The public API itself: every public name documented; options are keyword-only."""

import inspect

import pytest

import pkmdyn
from pkmdyn import control, dynamics, friction, io, kinematics, model, reactions, trajectories

MODULES = (pkmdyn, control, dynamics, friction, io, kinematics, model, reactions, trajectories)


@pytest.mark.parametrize("mod", MODULES, ids=lambda m: m.__name__)
def test_every_public_name_has_a_docstring(mod):
    for name in mod.__all__:
        obj = getattr(mod, name)
        if callable(obj):
            assert inspect.getdoc(obj), f"{mod.__name__}.{name} has no docstring"


@pytest.mark.parametrize(
    "fn",
    [
        pkmdyn.solve_reactions,
        pkmdyn.inverse_dynamics,
        pkmdyn.forward_dynamics,
        pkmdyn.paper_circle,
        control.simulate,
        control.make_controller,
    ],
)
def test_options_are_keyword_only(fn):
    params = inspect.signature(fn).parameters.values()
    positional = [p.name for p in params if p.kind is p.POSITIONAL_OR_KEYWORD]
    assert len(positional) <= 5, positional
    assert any(p.kind is p.KEYWORD_ONLY for p in params)


def test_unknown_keyword_rejected(model, circle):
    with pytest.raises(TypeError):
        pkmdyn.inverse_dynamics(model, circle.q, circle.qd, circle.qdd, frction=False)
