"""Ground schedules: liftoff and time triggers, the toe-clearance rule, presets, terrain."""

import math

import pytest

from ground import GroundChange, GroundModel, GroundSchedule, GroundSurface, drop, random_terrain, scenario, soft


def play(schedule, samples):
    model = GroundModel(schedule)
    return [model.update(t, contact, toe) for t, contact, toe in samples]


def test_drop_lowers_after_first_liftoff_and_returns_once_the_toe_clears_zero():
    samples = [
        (0.0, False, 0.08), (0.1, True, 0.0), (0.2, False, 0.001),  # first liftoff
        (0.3, True, -0.05), (0.4, False, -0.049),  # second liftoff, toe still below 0
        (0.45, False, -0.001), (0.5, False, 0.002),  # the toe clears 0: ground comes back
    ]
    heights = [s.height for s in play(drop(), samples)]
    assert heights == [0.0, 0.0, -0.05, -0.05, -0.05, -0.05, 0.0]


def test_soft_turns_compliant_after_the_first_liftoff_and_stays():
    samples = [(0.0, False, 0.08), (0.1, True, 0.0), (0.2, False, 0.01), (0.3, True, -0.01), (0.4, False, 0.02)]
    compliances = [s.compliance for s in play(soft(), samples)]
    assert compliances == [0.0, 0.0, 1e-4, 1e-4, 1e-4]


def test_liftoff_change_never_applies_while_loaded():
    model = GroundModel(GroundSchedule(GroundSurface(), (GroundChange(GroundSurface(-0.1), after_liftoff=1),
                                                         GroundChange(GroundSurface(-0.2), after_liftoff=2))))
    model.update(0.0, True)
    model.update(0.05, True)  # loaded all along: nothing changes
    assert model.surface.height == 0.0 and model.liftoff_count == 0
    model.update(0.1, False)  # liftoff counted, change applied while unloaded
    assert model.surface.height == -0.1 and model.liftoff_count == 1
    model.update(0.2, True)
    model.update(0.25, True)  # loaded on the new surface: the next change waits for the next liftoff
    assert model.surface.height == -0.1 and model.liftoff_count == 1
    model.update(0.3, False)
    assert model.surface.height == -0.2 and model.liftoff_count == 2


def test_time_trigger_applies_at_the_first_sample_at_or_after_its_time():
    schedule = GroundSchedule(GroundSurface(), (GroundChange(GroundSurface(0.02, 5e-5), at_time=0.25),))
    surfaces = play(schedule, [(0.2, True, 0.0), (0.25, True, 0.0), (0.3, False, 0.1)])
    assert [s.height for s in surfaces] == [0.0, 0.02, 0.02]
    assert schedule.change_times == (0.25,)


def test_snapshot_restore():
    model = GroundModel(drop())
    model.update(0.0, True)
    saved = model.snapshot()
    model.update(0.1, False, 1.0)
    assert model.surface.height == -0.05
    model.restore(saved)
    assert model.surface.height == 0.0 and model.liftoff_count == 0


def test_presets_and_unknown_name():
    assert scenario("undisturbed").changes == ()
    assert scenario("drop", drop_depth=0.1).changes[0].surface.height == -0.1
    assert scenario("soft", soft_compliance=2e-4).changes[0].surface.compliance == 2e-4
    with pytest.raises(ValueError, match="unknown scenario 'dorp'.*drop"):
        scenario("dorp")


def test_random_terrain_is_seeded_and_bounded():
    a, b, c = random_terrain(7, 20), random_terrain(7, 20), random_terrain(8, 20)
    assert a == b and a != c
    for change in a.changes:
        assert -0.05 <= change.surface.height <= 0.05
        assert 0.0 <= change.surface.compliance <= 1e-4
    assert [ch.after_liftoff for ch in a.changes] == list(range(1, 21))


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: GroundSurface(math.nan), "height"),
        (lambda: GroundSurface(0.0, -1e-4), "compliance"),
        (lambda: GroundChange(GroundSurface()), "exactly one trigger"),
        (lambda: GroundChange(GroundSurface(), after_liftoff=0), "after_liftoff"),
        (lambda: GroundChange(GroundSurface(), at_time=math.inf), "at_time"),
        (lambda: random_terrain(0, 3, height_range=(0.1, -0.1)), "height_range"),
    ],
)
def test_invalid_ground_descriptions_are_refused(build, name):
    with pytest.raises(ValueError, match=name):
        build()
