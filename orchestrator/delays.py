"""Network channels between an operator station and its robot: delay, jitter and packet loss.

Each robot has two channels (docs/delays.md): *command* (operator -> robot) and *feedback*
(robot -> operator: the state the operator perceives, and the force at filter site "robot").
A channel sends one packet per communication step. The packet sent at step k arrives at step

    a_k = k + floor((delay + J_k) / h + 1/2),   J_k = jitter * U_k,  U_k uniform in [0, 1)

unless it is lost (with probability ``loss``). The receiver holds the newest packet it has
received; a packet older than that one (overtaken by a later packet with less jitter) is
discarded, so values are never reordered. Before the first arrival the receiver holds the
channel's initial value.

With a playout ``buffer`` every packet that is not lost arrives at k + floor((delay + jitter)
/ h + 1/2), the latest any packet could: a constant delay whatever the jitter (the jitter is
still drawn, and unused, so the stream stays the same).

Every channel draws from its own PCG64 stream, seeded by
``SeedSequence([seed, channel, *name.encode()])`` (channel 0: command, 1: feedback), two
uniforms per packet (loss, then jitter) whatever the settings, so a run is bit-reproducible
per seed and a robot's draws depend on nothing but its seed, its name and the channel.
"""
from __future__ import annotations

import math

import numpy as np

from .units import COLUMN, PLANT_OUTPUTS, Bus, DelayBlock, Unit, ViewBlock

#: Channel ids in the seed of a channel's random stream.
COMMAND, FEEDBACK = 0, 1
#: Packets drawn at a time (the draws do not depend on it: PCG64 draws one double per number).
_CHUNK = 1024


def channel_stream(seed: int, channel: int, robot: str) -> np.random.Generator:
    """The random stream of one channel of robot ``robot`` (see the module docstring)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), channel, *robot.encode()])))


class Channel:
    """One direction of one robot's link, ``width`` values per packet.

    ``delay`` and ``jitter`` in s, ``loss`` a probability in [0, 1]; ``rng`` the channel's
    stream (:func:`channel_stream`); ``buffer``: hold every packet to delay + jitter (the
    module docstring). :meth:`start` sets the step h (s) and the value the receiver holds
    before the first packet arrives.
    """

    def __init__(self, delay: float, jitter: float, loss: float, rng: np.random.Generator, width: int,
                 buffer: bool = False):
        self.delay, self.jitter, self.loss = float(delay), float(jitter), float(loss)
        self.rng = rng
        self.width = int(width)
        self.buffer = bool(buffer)

    def start(self, h: float, initial) -> None:
        if not (self.delay >= 0 and self.jitter >= 0 and 0 <= self.loss <= 1
                and math.isfinite(self.delay + self.jitter)):
            raise ValueError(f"channel delay = {self.delay!r} s, jitter = {self.jitter!r} s, loss = {self.loss!r}: "
                             "delay and jitter must be finite and >= 0, loss in [0, 1]")
        self.h = float(h)
        #: steps of the longest flight, the buffer's constant one
        self.longest = math.floor((self.delay + self.jitter) / h + 0.5)
        # slots for arrivals at steps k ... k + size - 1: the longest flight plus the current step
        self.size = self.longest + 2
        self._arrival = np.full(self.size, -1, dtype=np.int64)  # step at which the slot's packet arrives
        self._sent = np.full(self.size, -1, dtype=np.int64)  # step at which it was sent
        self._value = np.zeros((self.size, self.width))
        self.held = np.array(initial, dtype=float).reshape(self.width)
        self._held_sent = -1
        self._draws = np.empty((0, 2))
        self._first = 0  # packet number of _draws[0]

    def _draw(self, k: int) -> tuple[float, float]:
        i = k - self._first
        if i >= len(self._draws):
            self._first += len(self._draws)
            i = k - self._first
            self._draws = self.rng.random((_CHUNK, 2))
        u_loss, u_jitter = self._draws[i]
        return u_loss, u_jitter

    def transmit(self, k: int, value) -> np.ndarray:
        """Send the packet of step ``k`` (steps in order from 0) and return what the receiver holds at k."""
        u_loss, u_jitter = self._draw(k)
        if not u_loss < self.loss:
            if self.buffer:  # no packet is later than the longest flight: all wait for it
                a = k + self.longest
            else:
                a = k + math.floor((self.delay + self.jitter * u_jitter) / self.h + 0.5)
            slot = a % self.size  # this packet is the newest sent, so it wins a shared arrival step
            self._arrival[slot], self._sent[slot] = a, k
            self._value[slot] = value
        slot = k % self.size
        if self._arrival[slot] == k:
            if self._sent[slot] > self._held_sent:  # an overtaken packet is discarded
                self.held = self._value[slot].copy()
                self._held_sent = self._sent[slot]
            self._arrival[slot] = -1
        return self.held


class LinkBlock(Unit):
    """The channels of every robot in one direction, as a zero-time unit.

    At each step robot i's packet is ``source[i, columns]`` and what its receiver holds is
    written to ``target[i, to]`` (``to`` defaults to ``columns``; ``source`` and ``target``
    are buses, None is the master's). ``channels[i]`` is robot i's :class:`Channel`, or None
    for a robot whose values pass at once. ``initial`` chooses what a receiver holds before the first arrival:
    ``"zero"``, or ``"first"`` (the packet of step 0: the operator knows where its robot starts).
    """

    def __init__(self, name: str, channels: list, columns: tuple[str, ...], source: Bus | None = None,
                 target: Bus | None = None, initial: str = "zero", to: tuple[str, ...] | None = None):
        self.name = name
        self.channels = list(channels)
        self.columns = [COLUMN[c] for c in columns]
        self.to = [COLUMN[c] for c in (columns if to is None else to)]
        self._source, self._target, self.initial = source, target, initial

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self.src = (bus if self._source is None else self._source).data
        self.dst = (bus if self._target is None else self._target).data
        self._rows = [(i, ch) for i, ch in enumerate(self.channels) if ch is not None]
        self._h = h

    def step(self, k: int, t: float) -> None:
        packets = self.src[:, self.columns]
        if k == 0:  # the first packet is known only now
            for i, ch in self._rows:
                ch.start(self._h, packets[i] if self.initial == "first" else np.zeros(len(self.columns)))
        for i, ch in self._rows:  # packets is a copy: row i becomes what robot i's receiver holds
            packets[i] = ch.transmit(k, packets[i])
        self.dst[:, self.to] = packets


def _channels(scenario, which: str, extra: float = 0.0) -> list:
    """Each robot's ``which`` channel ("command" or "feedback"), None where values pass at once;
    ``extra`` (s) is added to every command delay."""
    out = []
    for r in scenario.robots:
        d = r.delays
        cfg = getattr(d, which) if d is not None else None
        if (cfg is None or cfg.ideal) and extra == 0:
            out.append(None)
            continue
        delay, jitter, loss, buffer = (cfg.delay, cfg.jitter, cfg.loss, cfg.buffer) if cfg is not None \
            else (0.0, 0.0, 0.0, False)
        seed = d.seed if d is not None else 0
        width = 2 if which == "command" else len(feedback_columns(scenario))
        out.append(Channel(delay + extra, jitter, loss,
                           channel_stream(seed, COMMAND if which == "command" else FEEDBACK, r.name), width,
                           buffer))
    return out


#: What a feedback packet holds: the plant outputs, and the force where it is computed at the robot.
FEEDBACK_COLUMNS = {"robot": PLANT_OUTPUTS + ("force",), "operator": PLANT_OUTPUTS}


def feedback_columns(scenario) -> tuple[str, ...]:
    """:data:`FEEDBACK_COLUMNS` of the scenario's site, and at site "robot" also the filter's
    output v_filter where some robot's device renders the force locally (docs/haptics.md, "The
    local loop"): its station needs v_new, not only the force."""
    from .haptics.local import renders_locally

    site = scenario.filter.site
    if site == "robot" and renders_locally(scenario):
        return FEEDBACK_COLUMNS[site] + ("v_filter",)
    return FEEDBACK_COLUMNS[site]


def wire_blocks(scenario, sources: Unit, avoidance: Unit, haptic: Unit) -> list[Unit]:
    """The zero-time units of ``scenario`` in schedule order, with its robots' links (docs/delays.md).

    Without any ``delays`` table: sources, avoidance, haptic and the top-level ``delay`` on the
    filter's output, as always. With one, the operator sources run on the perceived bus (the
    feedback channels' output), and the avoidance and haptic blocks where ``filter.site`` says:
    at "robot" on the fresh state and the commands the command channels delivered, then the
    top-level ``delay``; at "operator" on the perceived bus, and the command channels (their
    delays plus the top-level ``delay``) carry v_filter, omega_filter to v_new, omega_new.
    """
    if all(r.delays is None for r in scenario.robots):
        return [sources, avoidance, haptic, DelayBlock(scenario.delay)]
    site = scenario.filter.site
    names = scenario.robot_names
    perceived = Bus(names)
    commands, filtered = ("v_ref", "omega_ref"), ("v_filter", "omega_filter")
    feedback = LinkBlock("feedback", _channels(scenario, "feedback"), feedback_columns(scenario),
                         target=perceived, initial="first")
    operator = ViewBlock(sources, perceived, outputs=commands)
    if site == "operator":
        return [feedback, operator,
                ViewBlock(avoidance, perceived, outputs=filtered),
                ViewBlock(haptic, perceived, outputs=("force",)),
                LinkBlock("command", _channels(scenario, "command", scenario.delay), filtered,
                          to=("v_new", "omega_new"))]
    at_robot = Bus(names)
    return [feedback, operator,
            LinkBlock("command", _channels(scenario, "command"), commands, target=at_robot),
            ViewBlock(avoidance, at_robot, inputs=PLANT_OUTPUTS, outputs=filtered),
            ViewBlock(haptic, at_robot, outputs=("force",)),
            DelayBlock(scenario.delay)]


def filter_command_channels(scenario) -> list | None:
    """The channels between the operators and the filter, fresh (their streams at packet 0),
    as :func:`wire_blocks` builds them: at site "robot" with some robot's ``delays``, each
    robot's command channel (None where its commands pass at once); None when every filter
    takes its operator's command as sent (no ``delays`` table, or site "operator"). Replayed
    on the recorded v_ref, omega_ref they give the command each filter received
    (:mod:`orchestrator.transparency`)."""
    if all(r.delays is None for r in scenario.robots) or scenario.filter.site == "operator":
        return None
    return _channels(scenario, "command")
