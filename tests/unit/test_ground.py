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


def test_random_terrain_draws_over_the_whole_ranges_it_is_given():
    terrain = random_terrain(11, 200, height_range=(-0.04, 0.02), compliance_range=(1e-5, 2e-4))
    heights = [c.surface.height for c in terrain.changes]
    compliances = [c.surface.compliance for c in terrain.changes]
    # 200 uniform draws: each tenth of a range is hit (a miss has odds 200 * 0.9**200, about 1e-7).
    for values, (low, high) in ((heights, (-0.04, 0.02)), (compliances, (1e-5, 2e-4))):
        assert low <= min(values) < low + 0.1 * (high - low) and high - 0.1 * (high - low) < max(values) <= high
    assert terrain.initial == GroundSurface(0.0, 0.0) and terrain.name == "random-terrain-11"


def test_presets_are_named_as_the_scenario():
    for name in ("undisturbed", "drop", "soft"):
        assert scenario(name).name == name and scenario(name).initial == GroundSurface(0.0, 0.0)


def test_several_time_changes_play_in_time_order_whatever_the_order_given():
    late, early, middle = (GroundChange(GroundSurface(h, 0.0), at_time=t) for h, t in ((-0.03, 0.3), (-0.01, 0.1), (-0.02, 0.2)))
    heights = [s.height for s in play(GroundSchedule(GroundSurface(), (late, early, middle)),
                                      [(t, False, 1.0) for t in (0.0, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4)])]
    assert heights == [0.0, -0.01, -0.01, -0.02, -0.02, -0.03, -0.03]


@pytest.mark.parametrize("build, message", [
    (lambda: GroundSurface(math.nan), "GroundSurface.height must be a finite number, got nan"),
    (lambda: GroundSurface(0.0, -1e-4), "GroundSurface.compliance must be >= 0.0, got -0.0001"),
    (lambda: random_terrain(0, 3, compliance_range=(1e-4, 0.0)),
     "random_terrain.compliance_range must be (low, high) with low <= high, got (0.0001, 0.0)"),
])
def test_invalid_ground_descriptions_say_what_and_which_value(build, message):
    with pytest.raises(ValueError) as error:
        build()
    assert str(error.value) == message
    assert random_terrain(0, 2, height_range=(0.01, 0.01)).changes[0].surface.height == 0.01  # an empty range is allowed
