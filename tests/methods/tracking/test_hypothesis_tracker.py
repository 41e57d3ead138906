"""The hypothesis tracker: odometry fused with map matches, a kidnap recovered, a copy never trusted."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from groundmap.datasets._session import Frame, Pose, Session
from groundmap.methods.tracking._bank import CONFIRM_RATIO, MIN_SUPPORT, HypothesisTracker
from groundmap.methods.tracking._budget import WARN_AFTER_S, SearchBudget
from groundmap.methods.tracking._hypotheses import MATCH_SIGMA_PX, Hypothesis
from groundmap.methods.tracking._motion import Motion, OdometryMotion, VisualMotion, relative_motion
from groundmap.methods.tracking._run import run_track
from groundmap.methods.tracking._tracker import LOST, TRACK
from support.mcap import STEP, PlantedFloor
from support.tracking import drifting_odometry, loop, robust_method

#: Half-size (texture px) of the block copied elsewhere on the floor with copies.
COPY_HALF = (52, 40)


@pytest.fixture(scope="module")
def floor():
    return PlantedFloor(seed=3)


@pytest.fixture(scope="module")
def gmap(floor):
    return robust_method().build_map(floor.survey)


def copied_floor(source_centre, copy_centre) -> PlantedFloor:
    """A planted floor whose block around ``source_centre`` is repeated around ``copy_centre``, surveyed
    after the copy (a print repeated on a laminate)."""
    floor = PlantedFloor(seed=5)
    (x0, y0), (x1, y1) = (map(int, source_centre)), (map(int, copy_centre))
    hx, hy = COPY_HALF
    floor.texture[y1 - hy:y1 + hy, x1 - hx:x1 + hx] = floor.texture[y0 - hy:y0 + hy, x0 - hx:x0 + hx]
    floor.survey = Session([Frame(f.index, f.stamp_ns, floor.cut(_centre(floor, f.pose)), f.pose)
                            for f in floor.survey.frames], floor.MM_PER_PX, "survey", floor.survey.meta)
    return floor


def _centre(floor, pose: Pose):
    s = floor.MM_PER_PX / 1000.0
    return pose.x_m / s + floor.origin[0], pose.y_m / s + floor.origin[1]


def errors_px(floor, gmap, summary, centres):
    truth = np.array([floor.to_map(gmap, c) for c in centres])
    found = np.array([(s.estimate.x_px, s.estimate.y_px) for s in summary.steps])
    return np.hypot(*(found - truth).T)


def test_odometry_and_map_matches_follow_a_drive(floor, gmap):
    centres = loop(40)
    frames = floor.path(centres)
    tracker = HypothesisTracker(robust_method(), gmap,
                                motion=OdometryMotion(drifting_odometry([f.pose for f in frames])))
    summary = run_track(frames, tracker, progress=False)
    errors = errors_px(floor, gmap, summary, centres)
    assert errors.max() < 1.0
    steps = summary.steps
    assert [s.mode for s in steps[1:]] == [TRACK] * (len(steps) - 1)
    assert [s.confident for s in steps[:MIN_SUPPORT + 1]] == [False] * (MIN_SUPPORT - 1) + [True, True]
    assert all(s.confident for s in steps[MIN_SUPPORT:])
    # The window follows the odometry's uncertainty, a few pixels, not a motion-sized guess.
    assert max(s.radius_px for s in steps[1:]) < 8.0
    # A covariance of a fraction of a pixel: the match's, not the odometry's drift.
    assert all(np.sqrt(np.linalg.eigvalsh(s.covariance[:2, :2]).max()) < 1.0 for s in steps[1:])


def test_without_odometry_the_frames_own_shift_moves_the_hypothesis(floor, gmap):
    centres = loop(30)
    tracker = HypothesisTracker(robust_method(), gmap, motion=VisualMotion(floor.MM_PER_PX))
    summary = run_track(floor.path(centres), tracker, progress=False)
    assert errors_px(floor, gmap, summary, centres).max() < 1.0
    assert summary.tracked == len(centres) - 1 and all(s.confident for s in summary.steps[MIN_SUPPORT:])


def test_a_kidnap_is_noticed_at_once_and_recovered_within_a_few_frames(floor, gmap):
    before = [(110.5 + 2 * k, 100.5) for k in range(12)]
    after = [(190.5, 160.5 + 2 * k) for k in range(12)]   # lifted and put down 100 px away
    centres = before + after
    frames = floor.path(centres)
    odometry = drifting_odometry([f.pose for f in frames], frozen=len(before))
    summary = run_track(frames, HypothesisTracker(robust_method(), gmap, motion=OdometryMotion(odometry)),
                        progress=False)
    errors = errors_px(floor, gmap, summary, centres)
    confident = np.array([s.confident for s in summary.steps])
    assert not confident[errors > 1.0].any()          # never confident while wrong
    kidnap = len(before)
    assert not confident[kidnap]
    recovered = next(k for k in range(kidnap, len(centres)) if confident[k]) - kidnap
    assert recovered <= MIN_SUPPORT
    assert (errors[kidnap + recovered:] < 1.0).all() and confident[kidnap + recovered:].all()


class AmbiguousCopies:
    """A method whose global answers follow the located rule's contract for copies: when its two best
    distinct places score alike, the answer is ``ambiguous`` with both as candidates."""

    def __init__(self, method):
        self.method = method

    def __getattr__(self, name):
        return getattr(self.method, name)

    def locate(self, gmap, image, **options):
        found = self.method.locate(gmap, image, **options)
        if "near" in options or found.verdict == "ambiguous" or len(found.candidates) < 2:
            return found
        first, second = found.candidates[:2]
        if second.score < CONFIRM_RATIO * first.score:
            return found
        return found.decided("ambiguous", "two places match", 1.0, (first, second))


def test_a_copy_keeps_the_pose_unconfident_until_driving_tells_them_apart():
    source, copy = (95.5, 120.5), (215.5, 120.5)
    floor = copied_floor(source, copy)
    method = AmbiguousCopies(robust_method())
    gmap = method.build_map(floor.survey)
    # The method's candidates name both places, scoring alike: the answer is ambiguous.
    found = method.locate(gmap, floor.cut(copy)[24:96, 32:128], candidates=3)
    assert found.verdict == "ambiguous"
    places = sorted((c.x_px, c.y_px) for c in found.candidates)
    assert np.allclose(places, sorted(floor.to_map(gmap, p) for p in (source, copy)), atol=1.0)
    # The robot starts on the copy, stays on the repeated block for a while, then drives down out of it.
    centres = [(copy[0], copy[1] + 2 * k) for k in range(30)]
    frames = floor.path(centres)
    tracker = HypothesisTracker(method, gmap, motion=OdometryMotion([(f.stamp_ns, f.pose) for f in frames]))
    summary = run_track(frames, tracker, progress=False)
    errors = errors_px(floor, gmap, summary, centres)
    steps = summary.steps
    assert len(steps[0].hypotheses) == 2 and not steps[0].confident
    confident = np.array([s.confident for s in steps])
    assert not confident[errors > 1.0].any()
    # While both places explain the frames, both are listed and the answer is ambiguous, never located.
    ambiguous = [k for k, s in enumerate(steps) if s.estimate.verdict == "ambiguous"]
    assert len(ambiguous) >= MIN_SUPPORT and all(len(steps[k].hypotheses) == 2 for k in ambiguous)
    assert not any(steps[k].estimate.located or confident[k] for k in ambiguous)
    # Out of the block the copy fails its window, and the true place is trusted again.
    assert confident[-5:].all() and (errors[-5:] < 1.0).all() and len(steps[-1].hypotheses) == 1
    assert [s.estimate.located for s in steps] == list(confident)


def test_a_place_that_no_answer_locates_is_never_followed(floor, gmap):
    """A global answer the located rule does not trust (not found) gives no hypothesis, however well it
    scores: the tracker reports lost rather than follow a guess."""
    class NeverLocated(AmbiguousCopies):
        def locate(self, gmap, image, **options):
            found = self.method.locate(gmap, image, **options)
            return found if "near" in options else found.decided("not_found", "planted", 1.0)

    frames = floor.path(loop(8))
    summary = run_track(frames, HypothesisTracker(NeverLocated(robust_method()), gmap), progress=False)
    assert [s.mode for s in summary.steps] == [LOST] * len(frames)
    assert not any(s.estimate.located or s.hypotheses for s in summary.steps)


def test_a_frame_without_texture_loses_the_tracker(floor, gmap):
    frames = floor.path(loop(10))
    flat = np.full_like(frames[0].image, 128)
    frames = frames[:6] + [Frame(f.index, f.stamp_ns, flat, f.pose) for f in frames[6:]]
    odometry = OdometryMotion([(f.stamp_ns, f.pose) for f in frames])
    summary = run_track(frames, HypothesisTracker(robust_method(), gmap, motion=odometry), progress=False)
    modes = [s.mode for s in summary.steps]
    assert modes[-1] == LOST and not summary.steps[-1].estimate.located and not summary.steps[-1].confident
    assert not any(s.confident for s in summary.steps[6:])


def test_off_the_map_the_odometry_carries_the_pose_until_the_map_confirms_it_again(floor, gmap):
    """A robot that drives off the map and back: no pose is vouched for off the map, and back on it the
    hypothesis carried by the odometry is confirmed at once, right, with no global search."""
    on = loop(12)
    off = [(on[-1][0], on[-1][1] + 2 * k) for k in range(1, 9)]
    back = [(on[-1][0], on[-1][1] + 16 - 2 * k) for k in range(1, 13)]
    centres = on + off + back
    frames = floor.path(centres)
    blank = np.zeros_like(frames[0].image)   # what the camera sees where no survey went
    frames = [Frame(f.index, f.stamp_ns, blank if len(on) <= k < len(on) + len(off) else f.image, f.pose)
              for k, f in enumerate(frames)]
    tracker = HypothesisTracker(robust_method(), gmap,
                                motion=OdometryMotion(drifting_odometry([f.pose for f in frames])))
    on_map = tracker._on_map   # planted: off the map
    tracker._on_map = lambda h, shape, radius, n=len(on), m=len(off): (None if n <= tracker.frame < n + m
                                                                       else on_map(h, shape, radius))
    summary = run_track(frames, tracker, progress=False)
    steps = summary.steps
    errors = errors_px(floor, gmap, summary, centres)
    confident = np.array([s.confident for s in steps])
    assert not confident[len(on):len(on) + len(off)].any() and not confident[errors > 1.0].any()
    assert summary.lost == 0 and all(s.mode != "global" for s in steps[len(on):])
    assert confident[len(on) + len(off) + MIN_SUPPORT:].all()


class NoisyMatches(AmbiguousCopies):
    """The method, its windowed answers moved by planted noise of the standard deviation the tracker's
    filter assumes for a map match."""

    def __init__(self, method, rng):
        super().__init__(method)
        self.rng = rng

    def locate(self, gmap, image, **options):
        found = self.method.locate(gmap, image, **options)
        if "near" not in options:
            return found
        dx, dy = self.rng.normal(0.0, MATCH_SIGMA_PX, 2)
        return replace(found, x_px=found.x_px + dx, y_px=found.y_px + dy, located=None)


def _coverage_drive(floor, gmap, seed: int) -> list[bool]:
    """Whether the truth lies in the 95 % ellipse of the published covariance, per confident frame of a
    drive whose odometry and matches are exactly as noisy as the filter says."""
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1) = floor.x_range, floor.y_range
    cx, cy, rx, ry = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 - 4, (y1 - y0) / 2 - 4
    centres = [(cx + rx * math.sin(k / 12), cy + ry * math.sin(k / 19)) for k in range(240)]
    frames = floor.path(centres)
    noise = OdometryMotion.noise
    odometry, pose = [(frames[0].stamp_ns, frames[0].pose)], frames[0].pose
    for before, after in zip(frames, frames[1:]):   # each step as wrong as the filter's motion noise says
        step = relative_motion(before.pose, after.pose)
        var_t, var_r = noise.variances(step)
        du, dv = step.du_m + rng.normal(0, math.sqrt(var_t)), step.dv_m + rng.normal(0, math.sqrt(var_t))
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        pose = Pose(pose.x_m + c * du - s * dv, pose.y_m + s * du + c * dv,
                    pose.yaw + step.dyaw + rng.normal(0, math.sqrt(var_r)))
        odometry.append((after.stamp_ns, pose))
    tracker = HypothesisTracker(NoisyMatches(robust_method(), rng), gmap, motion=OdometryMotion(odometry))
    summary = run_track(frames, tracker, progress=False)
    inside = []
    for step, centre in zip(summary.steps, centres):
        if step.confident:
            error = np.array([step.estimate.x_px, step.estimate.y_px]) - floor.to_map(gmap, centre)
            inside.append(bool(error @ np.linalg.solve(step.covariance[:2, :2], error) <= 5.991))
    return inside


def test_the_published_covariance_holds_the_truth_at_its_stated_rate(floor, gmap):
    """Odometry and matches as noisy as the filter says: the truth lies inside the 95 % ellipse of the
    covariance in about 95 % of the frames (neither far more, too cautious, nor far fewer, overconfident;
    the map's own sub-pixel offset from the planted truth makes it a few points fewer)."""
    inside = sum((_coverage_drive(floor, gmap, seed) for seed in (1, 2, 3)), [])
    assert len(inside) > 600
    assert 0.88 <= np.mean(inside) <= 0.99


def test_a_drive_over_another_floor_warns_once_and_goes_on(floor, gmap):
    """Frames of a floor the map does not hold: nothing is followed, one warning says so within a few
    seconds of stamps (naming what the searches saw), and the tracker still answers every frame."""
    other = PlantedFloor(seed=11)
    centres = [(other.x_range[0] + 20.5 + k, other.y_range[0] + 20.5) for k in range(45)]   # 4.5 s at 10 Hz
    frames = other.path(centres)
    tracker = HypothesisTracker(robust_method(), gmap, motion=OdometryMotion([(f.stamp_ns, f.pose) for f in frames]))
    with pytest.warns(UserWarning) as caught:
        summary = run_track(frames, tracker, progress=False)
    messages = [str(w.message) for w in caught if "may not match this map" in str(w.message)]
    assert len(messages) == 1 and "whole-map searches" in messages[0] and "\n" not in messages[0]
    assert summary.frames == len(frames) and not any(s.confident for s in summary.steps)
    warned_after_s = float(messages[0].split("nothing located in ")[1].split(" s")[0])
    assert WARN_AFTER_S <= warned_after_s < WARN_AFTER_S + 2 * STEP * 1e-9


def test_the_search_budget_follows_the_camera_clock():
    """Global searches may take SEARCH_SHARE of the stamps' time: a search that overdraws the budget holds
    the next ones back until the camera's clock has paid it off; saved time is capped."""
    budget = SearchBudget(share=0.5, saved_s=0.5)
    stamp = 0
    budget.tick(stamp)
    assert budget.allows()
    budget.spend(0.8)                     # one slow search overdraws the saved 0.5 s by 0.3 s
    waited = 0
    while not budget.allows():
        stamp += 33_333_333
        budget.tick(stamp)
        waited += 1
    assert waited == 19                   # 0.3 s at half of 33.3 ms a frame: 18 frames and a bit
    for _ in range(1000):                 # a long tracked stretch saves at most saved_s
        stamp += 33_333_333
        budget.tick(stamp)
    assert budget.credit == pytest.approx(0.5)


@pytest.mark.parametrize("match_sigma_px", [0.1, 0.5, 1.5])
def test_the_published_covariance_follows_how_precise_the_matches_are(match_sigma_px):
    """Matches more (or less) precise than the filter assumes: its own covariance is too cautious (or
    too bold), the published one, scaled by its innovations' consistency, holds the truth in its 95 %
    ellipse in about 95 % of the frames either way (no truth used to scale it)."""
    rng = np.random.default_rng(4)
    h = Hypothesis(100.0, 100.0, 0.0)
    motion, noise, px_per_m = Motion(0.002, 0.0, 0.0), OdometryMotion.noise, 800.0
    truth = np.array([100.0, 100.0])
    var_t, _ = noise.variances(motion)
    raw, published = [], []
    for k in range(600):
        step = motion.du_m * px_per_m + rng.normal(0.0, math.sqrt(var_t) * px_per_m)
        truth = truth + (step, rng.normal(0.0, math.sqrt(var_t) * px_per_m))
        h.predict(motion, noise, px_per_m)
        measured = truth + rng.normal(0.0, match_sigma_px, 2)
        h.correct(*measured, 0.0, 0.99, k)
        if k >= 30:
            error = truth - (h.x, h.y)
            raw.append(error @ np.linalg.solve(h.cov[:2, :2], error) <= 5.991)
            cov = h.published_covariance()[:2, :2]
            published.append(error @ np.linalg.solve(cov, error) <= 5.991)
    assert 0.88 <= np.mean(published) <= 0.99
    if match_sigma_px < MATCH_SIGMA_PX:
        assert np.mean(raw) > 0.99


def _first_refuted(matches, frames: int = 300, seed: int = 5):
    """Drive a hypothesis born at the truth for ``frames`` frames of odometry (its noise at the model's
    level), correcting it by ``matches(k, truth, predicted, rng)`` each frame; the frames it was refuted in."""
    rng = np.random.default_rng(seed)
    motion, noise, px_per_m = Motion(0.01, 0.0, 0.0), OdometryMotion.noise, 800.0   # 0.3 m/s at 30 Hz
    var_t, _ = noise.variances(motion)
    h = Hypothesis(100.0, 100.0, 0.0).born_at(1.0)
    truth, refuted = np.array([100.0, 100.0]), []
    for k in range(frames):
        truth = truth + (motion.du_m * px_per_m, 0.0) + rng.normal(0.0, math.sqrt(var_t) * px_per_m, 2) / 2
        h.predict(motion, noise, px_per_m)
        h.correct(*matches(k, truth, np.array([h.x, h.y]), rng), 0.0, 0.99, k)
        if h.refuted:
            refuted.append(k)
    return refuted


def test_matches_that_wander_off_the_odometry_refute_a_hypothesis():
    """The true place's matches (0.3 px scatter) agree with the odometry: refuted in under 1 % of 300
    frames; peaks of chance anywhere within 3 px of the prediction, or a likeness sliding 0.5 px a frame
    off the odometry (a partial copy), are refuted within the odometry's second."""
    right = _first_refuted(lambda k, truth, predicted, rng: truth + rng.normal(0.0, 0.3, 2))
    assert len(right) < 3
    chance = _first_refuted(lambda k, truth, predicted, rng: predicted + rng.uniform(-3.0, 3.0, 2))
    assert chance and chance[0] < 15
    sliding = _first_refuted(lambda k, truth, predicted, rng: truth + (0.5 * k, 0.0) + rng.normal(0.0, 0.3, 2))
    assert sliding and sliding[0] < 30


@pytest.mark.parametrize("score, anchored", [(0.96, True), (0.87, False)])
def test_the_last_place_of_an_ambiguous_answer_is_anchored_only_while_it_matches_as_at_its_birth(
        floor, gmap, score, anchored):
    """The true place, its siblings refuted, still explains the view as when it was found: anchored. A
    look-alike left over when the true place was not among the answer's (a blurred picture of another
    floor matched the grain everywhere at 0.97, its window since at 0.87) is not, and never confident."""
    tracker = HypothesisTracker(robust_method(), gmap)
    tracker.frame = 20
    tracker.hypotheses = [Hypothesis(200.0, 150.0, 0.0, support=MIN_SUPPORT + 2, score=score, best_score=0.967,
                                     family=10, last_confirmed=19)]
    tracker._anchor_survivors()
    assert tracker.hypotheses[0].anchored is anchored


def test_a_copy_laid_the_other_way_round_is_not_taken_for_the_place():
    """A print repeated half a turn round (a laminate board laid the other way): the robot on the
    original, heading half a turn from the map's axes. The first search, at the map's heading, sees
    only the turned copy, which it calls located; the same view half a turn away stands out at the true
    place, so both are kept, neither trusted, until driving off the print refutes the copy."""
    source, copy = (95.5, 120.5), (215.5, 120.5)
    floor = PlantedFloor(seed=5)
    (x0, y0), (x1, y1), (hx, hy) = map(int, source), map(int, copy), COPY_HALF
    floor.texture[y1 - hy:y1 + hy, x1 - hx:x1 + hx] = floor.texture[y0 - hy:y0 + hy, x0 - hx:x0 + hx][::-1, ::-1]
    floor.survey = Session([Frame(f.index, f.stamp_ns, floor.cut(_centre(floor, f.pose)), f.pose)
                            for f in floor.survey.frames], floor.MM_PER_PX, "survey", floor.survey.meta)
    method = robust_method()
    gmap = method.build_map(floor.survey)
    centres = [(source[0], source[1] + 2 * k) for k in range(30)]
    frames = [Frame(f.index, f.stamp_ns, np.ascontiguousarray(f.image[::-1, ::-1]), replace(f.pose, yaw=math.pi))
              for f in floor.path(centres)]
    tracker = HypothesisTracker(method, gmap, motion=OdometryMotion([(f.stamp_ns, f.pose) for f in frames]))
    summary = run_track(frames, tracker, progress=False)
    errors = errors_px(floor, gmap, summary, centres)
    confident = np.array([s.confident for s in summary.steps])
    assert summary.steps[0].estimate.verdict == "ambiguous" and len(summary.steps[0].hypotheses) == 2
    assert not confident[errors > 1.0].any()
    assert confident[-5:].all() and (errors[-5:] < 1.0).all()


def test_matches_that_keep_turning_a_hypothesis_the_odometry_holds_straight_refute_it():
    """A look-alike whose windows turn it 3° a frame while the odometry says the robot drives straight
    (a blurred picture of another floor matched on a grain) is refuted within a few frames; matches
    whose heading scatters by 0.2° about the odometry's are not, in 300 frames."""
    motion, noise, px_per_m = Motion(0.01, 0.0, 0.0), OdometryMotion.noise, 800.0
    rng = np.random.default_rng(6)
    for turn_deg, scatter_deg in ((0.0, 0.2), (3.0, 0.2)):
        h = Hypothesis(100.0, 100.0, 0.0).born_at(1.0)
        refuted = []
        for k in range(300):
            h.predict(motion, noise, px_per_m)
            yaw = h.yaw + math.radians(turn_deg + rng.normal(0.0, scatter_deg))
            h.correct(h.x + rng.normal(0.0, 0.3), h.y + rng.normal(0.0, 0.3), yaw, 0.99, k)
            if h.refuted:
                refuted.append(k)
        if turn_deg:
            assert refuted and refuted[0] < 5
        else:
            assert len(refuted) < 3
