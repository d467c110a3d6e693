"""A run's data from its bag alone (no ROS): the topics a report reads, the phases, the key times.

Times are sim times (header stamps) throughout; plan times are shifted to sim time by the start
of the TAKEOFF phase (the controllers' plan clock), or, without /control_phase, by the measured
lift-off minus the planned one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from humanoid_description import graph
from humanoid_recording.bag_reader import Bag, BagError, TopicSeries, read_bag
from humanoid_recording.evaluation import (first_liftoff_and_touchdown, motion_segment,
                                           support_contacts, take_offs)

# The topics a report reads.
REPORT_TOPICS = (graph.ROBOT_STATE, graph.JOINT_STATES, graph.ACTUATOR_STATE, graph.JOINT_COMMAND,
                 graph.MOTION_PLAN, graph.CONTROL_PHASE, graph.MPC_SOLUTION)
# Periodic topics: a message stamped earlier than one logged before it is dropped (see
# _drop_out_of_order); the event topics (/motion_plan, /control_phase) are kept as they are.
PERIODIC_TOPICS = (graph.ROBOT_STATE, graph.JOINT_STATES, graph.ACTUATOR_STATE, graph.JOINT_COMMAND,
                   graph.MPC_SOLUTION)
# Margin of the motion window before the take-off starts, s.
WINDOW_LEAD_S = 0.3


@dataclass
class PhaseSpan:
    """One phase of /control_phase: [start, end) in sim time and why it began."""

    name: str
    start: float
    end: float
    cause: str


@dataclass
class RunData:
    """The topics of a run that a report reads, and the run's key times (sim time, s)."""

    bag_path: Path
    series: dict[str, TopicSeries]
    missing_topics: list[str]
    unreadable: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    plan: object = None
    phases: list[PhaseSpan] = field(default_factory=list)
    start_time: float = 0.0
    end_time: float = 0.0
    takeoff_start: float | None = None
    liftoff: float | None = None
    touchdown: float | None = None
    plan_start: float | None = None

    def has(self, *topics: str) -> bool:
        """Whether every topic is in the bag with at least one message."""
        return all(t in self.series and len(self.series[t]) for t in topics)

    def motion_window(self) -> tuple[float, float]:
        """From a little before the take-off starts to the end of the recording."""
        start = self.start_time
        if self.takeoff_start is not None:
            start = max(start, self.takeoff_start - WINDOW_LEAD_S)
        return start, max(self.end_time, start + 1e-3)

    def phase_at(self, time: float) -> str:
        """Name of the phase at a sim time ('' when unknown)."""
        for span in self.phases:
            if span.start <= time < span.end:
                return span.name
        return self.phases[-1].name if self.phases and time >= self.phases[-1].start else ''


def load_run(bag_path: str | os.PathLike, motion_index: int | None = None) -> RunData:
    """Read the report's topics of a bag and find the run's key times.

    :param motion_index: which motion of a bag holding a sequence (evaluation.motion_segment:
        its TAKEOFF to the next one, with the plan it executed); None: the first take-off's
        times in the whole bag.
    :raises BagError: when the path is not a bag.
    :raises ValueError: when the bag has no motion_index-th take-off.
    """
    bag = Bag(bag_path)
    present = [t for t in REPORT_TOPICS if t in bag.topics and bag.topics[t].message_count > 0]
    unreadable: dict[str, str] = {}
    try:
        series = read_bag(bag_path, present)
    except BagError:
        # One topic whose schema does not decode must not cost the others: read them one by one.
        series = {}
        for topic in present:
            try:
                series.update(read_bag(bag_path, [topic]))
            except BagError as error:
                unreadable[topic] = str(error)
    plan, phase_window = None, None
    if motion_index is not None:
        starts = [start for start, _ in take_offs(series)]
        series, plan, _ = motion_segment(series, motion_index, PERIODIC_TOPICS)
        if starts:
            phase_window = (starts[motion_index], starts[motion_index + 1]
                            if motion_index + 1 < len(starts) else np.inf)
    missing = [t for t in REPORT_TOPICS if t not in series]
    run = RunData(Path(bag_path), series, missing, unreadable, plan=plan)
    for topic in PERIODIC_TOPICS:
        if topic in series:
            series[topic], dropped = _drop_out_of_order(series[topic])
            if dropped:
                examples = ', '.join(f'{t:.3f} s' for t in dropped[:3])
                run.notes.append(f'{topic}: {len(dropped)} message(s) stamped earlier than a '
                                 f'message logged before them, left out (stamps {examples}'
                                 f'{", ..." if len(dropped) > 3 else ""})')
    _find_key_times(run, phase_window)
    return run


def _drop_out_of_order(series: TopicSeries) -> tuple[TopicSeries, list[float]]:
    """The series without messages whose stamp is not later than every stamp logged before.

    A periodic publisher's stamps only grow; one that goes back (e.g. a state of sim time
    14.000 stamped 13.000 by a rounding slip) would be drawn at the wrong time. Returns the
    kept series and the stamps (s) left out.
    """
    stamps = series.publish_time_ns
    if stamps.size < 2:
        return series, []
    previous_max = np.maximum.accumulate(np.concatenate([[np.iinfo(np.int64).min],
                                                         stamps[:-1]]))
    keep = stamps > previous_max
    if keep.all():
        return series, []
    index = np.flatnonzero(keep)
    kept = TopicSeries(series.topic, series.type, series.log_time_ns[index], stamps[index],
                       [series.raw[i] for i in index],
                       [series.messages[i] for i in index] if series.messages else [])
    return kept, [float(t) * 1e-9 for t in stamps[~keep]]


def _find_key_times(run: RunData, phase_window: tuple[float, float] | None = None) -> None:
    """phase_window: [start, end) of a motion of a sequence (its phases start in it)."""
    times = [s.publish_time_s for s in run.series.values() if len(s)
             and s.topic not in (graph.MOTION_PLAN, graph.CONTROL_PHASE)]
    if times:
        run.start_time = float(min(t.min() for t in times))
        run.end_time = float(max(t.max() for t in times))
    if run.plan is None and run.has(graph.MOTION_PLAN):
        run.plan = run.series[graph.MOTION_PLAN].messages[-1]
    if run.has(graph.CONTROL_PHASE):
        entries = sorted({(float(m.phase_start_time), m.phase_name, m.cause)
                          for m in run.series[graph.CONTROL_PHASE].messages
                          if phase_window is None
                          or phase_window[0] - 1e-6 <= m.phase_start_time < phase_window[1]})
        for i, (start, name, cause) in enumerate(entries):
            end = entries[i + 1][0] if i + 1 < len(entries) else max(run.end_time, start)
            run.phases.append(PhaseSpan(name, start, end, cause))
        run.end_time = max(run.end_time, run.phases[-1].start)
    if run.has(graph.ROBOT_STATE):
        state = run.series[graph.ROBOT_STATE]
        contacts = np.asarray(state.field('foot_contact'), dtype=bool)
        run.liftoff, run.touchdown = first_liftoff_and_touchdown(
            state.publish_time_s, contacts, support_contacts(state, run.plan))
    starts = {}
    for span in run.phases:
        starts.setdefault(span.name, span.start)
    run.takeoff_start = starts.get('TAKEOFF')
    if run.liftoff is None:
        run.liftoff = starts.get('FLIGHT')
    if run.touchdown is None:
        run.touchdown = starts.get('LANDING')
    if run.takeoff_start is not None:
        run.plan_start = run.takeoff_start
    elif run.plan is not None and run.liftoff is not None:
        run.plan_start = run.liftoff - float(run.plan.liftoff_time)
        run.takeoff_start = run.plan_start


def vectors(series: TopicSeries, path: str) -> np.ndarray:
    """(N, 3) of a geometry_msgs vector/point field."""
    return np.stack([np.asarray(series.field(f'{path}.{a}'), dtype=float) for a in 'xyz'], -1)


def nearest_index(source_time: np.ndarray, target_time: np.ndarray) -> np.ndarray:
    """Index into sorted ``source_time`` of the sample nearest each ``target_time``."""
    right = np.clip(np.searchsorted(source_time, target_time), 1, len(source_time) - 1)
    left = right - 1
    if len(source_time) == 1:
        return np.zeros(len(target_time), dtype=int)
    choose_left = np.abs(target_time - source_time[left]) <= np.abs(source_time[right]
                                                                     - target_time)
    return np.where(choose_left, left, right)


def stamp_order(series: TopicSeries) -> np.ndarray:
    """Order of a topic's messages by header stamp (they may be logged out of order)."""
    return np.argsort(series.publish_time_s, kind='stable')
