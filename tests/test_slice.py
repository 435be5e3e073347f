"""The property slice (cyber reduction), computed from the System description."""

import pytest
from toy_plant import WrongTank, tank_system

from pytest_cpsprop import Component, Float, Space, System
from pytest_cpsprop.errors import PropertyError, SystemDefinitionError


def test_slice_keeps_writers_of_the_property_signals_and_takes_stand_ins():
    sl = tank_system().slice("always(level < 10.0)")
    assert sl.kept == ("tank", "controller")
    assert sl.dropped == ("alarm",)
    assert sl.stand_ins == {"tank": "reduced_tank"}
    assert [c.label for c in sl.components] == ["reduced_tank", "controller"]
    assert sl.property_signals == ("level",)
    assert sl.state_dims == {"reduced_tank": 1, "controller": 0}
    assert sl.line() == ("slice: 2/3 components; signals level; stand-ins "
                         "tank->reduced_tank; dropped alarm")


def test_slice_parameters_are_those_of_kept_components_and_the_property():
    sl = tank_system().slice("always(level < alarm_level)")
    assert sl.property_params == ("alarm_level",)
    assert set(sl.params) == {"level0", "setpoint", "gain", "patched", "alarm_level"}
    sl = tank_system().slice("always(level < 10)")
    assert "alarm_level" not in sl.params


def test_a_property_on_the_alarm_keeps_everything():
    sl = tank_system().slice("always(alarm < 0.5)")
    assert sl.kept == ("tank", "controller", "alarm") and sl.dropped == ()


def test_without_stand_ins_the_full_components_are_kept():
    sl = tank_system(stand_in=None).slice("always(level < 10.0)")
    assert sl.stand_ins == {} and [c.label for c in sl.components] == ["tank", "controller"]


class Plant(Component):
    name = "plant"
    reads = ("u",)
    writes = ("pos", "vel", "temp")
    rate = 10.0
    feedthrough = False
    state = ("pos", "vel", "temp")

    def step(self, t, bus):
        return {}


class Reduced(Component):
    name = "reduced_plant"
    reads = ()
    writes = ("pos",)
    rate = 10.0
    feedthrough = False

    def step(self, t, bus):
        return {}


class Ctrl(Component):
    name = "ctrl"
    reads = ("pos",)
    writes = ("u",)
    rate = 10.0

    def step(self, t, bus):
        return {}


def two_signal_system():
    return System([Plant(), Ctrl()], Space([Float("k", 0, 1)]), duration=1.0,
                  stand_ins={"plant": Reduced()})


def test_stand_in_is_used_when_it_writes_what_the_property_needs():
    sl = two_signal_system().slice("always(pos < 1)")
    assert sl.stand_ins == {"plant": "reduced_plant"}
    assert sl.dropped == ("ctrl",)  # the stand-in reads no input, so no controller


def test_stand_in_is_given_up_when_the_property_needs_a_signal_it_lacks():
    sl = two_signal_system().slice("always(pos < 1 and temp < 3)")
    assert sl.stand_ins == {}
    assert sl.kept == ("plant", "ctrl")


def test_unknown_signal_names_it_and_lists_what_is_available():
    with pytest.raises(PropertyError) as err:
        tank_system().slice("always(levl < 10.0)")
    msg = str(err.value)
    assert "'levl'" in msg and "signals available: alarm, inflow, level" in msg
    assert "parameters available:" in msg


class LoopA(Component):
    """With LoopB, a cycle in which both feed their input straight through."""

    name = "a"
    reads = ("y",)
    writes = ("x",)


class LoopB(Component):
    name = "b"
    reads = ("x",)
    writes = ("y",)


def test_algebraic_loop_names_the_components():
    from pytest_cpsprop.system import execution_order

    with pytest.raises(SystemDefinitionError, match=r"algebraic loop .* a -> b -> a"):
        execution_order([LoopA(), LoopB()])


def test_a_read_nobody_writes_is_refused_when_the_system_is_built():
    class Lonely(Component):
        name = "lonely"
        reads = ("ghost",)
        writes = ("x",)

    with pytest.raises(SystemDefinitionError, match="reads \\['ghost'\\], which no component"):
        System([Lonely()], Space([Float("k", 0, 1)]), duration=1.0)


def test_stand_in_that_writes_more_than_it_replaces_is_refused():
    class Bigger(Component):
        name = "bigger"
        writes = ("level", "extra")

    from toy_plant import Alarm, Controller, Tank, space

    with pytest.raises(SystemDefinitionError, match="writes \\['extra'\\]"):
        System([Tank(), Controller(), Alarm()], space(), duration=1.0,
               stand_ins={"tank": Bigger()})


def test_rates_must_divide_the_fastest():
    class Odd(Component):
        name = "odd"
        writes = ("z",)
        rate = 7.0

    from toy_plant import Alarm, Controller, Tank, space

    with pytest.raises(SystemDefinitionError, match=r"7\.0 Hz"):
        System([Tank(), Controller(), Alarm(), Odd()], space(), duration=1.0)


def test_slice_report_line_appears_in_the_failure(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=200)
        def test_flawed():
            pass
    """)
    result = toy.runpytest()
    result.stdout.fnmatch_lines(["*slice: 2/3 components; signals level; stand-ins "
                                 "tank->reduced_tank; dropped alarm*"])


def test_wrong_stand_in_is_still_sliced_the_same_way():
    sl = tank_system(stand_in=WrongTank).slice("always(level < 10.0)")
    assert sl.stand_ins == {"tank": "wrong_tank"}


def test_an_algebraic_loop_is_refused_when_the_system_is_built():
    with pytest.raises(SystemDefinitionError, match="algebraic loop"):
        System([LoopA(), LoopB()], Space([Float("k", 0, 1)]), duration=1.0)
