"""The front panel: one Bokeh document per browser page, on a :class:`ConsoleSession`.

Controls (the controller's real inputs, docs/interface.md): arm, disarm and the emergency stop
(also on Escape and on the space bar); pitch automatic/manual, the three blade settings as slide
bars over the linkage's ranges with the settings reached beside them (from the potentiometers,
through the linkage's forward kinematics, as the rig knows them), a jog per actuator (pulses,
direction, rate); speed automatic (desired rpm) or manual (the amplifier's 0–10 V reference
knob), the PID gains; the thrust vector (allocation on/off, axial thrust, a side-force pad:
click for magnitude and direction). Run: pause, single step, speed factor, stop.

Displays, refreshed every :data:`REFRESH_MS` from the session's ring buffer (only the samples
not yet drawn are sent): speed against its reference, actuator positions against targets,
blade settings, motor current and voltage, thrust and torque, the side force as a polar trace;
the rig's state, its link counters and the pacing overruns.

A page that does not hold the control seat shows everything, with every control disabled (and
its commands refused by the session whatever it sends).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.events import DocumentReady, Tap
from bokeh.layouts import column, row
from bokeh.models import (Button, ColumnDataSource, CustomJS, Div, RadioButtonGroup, Range1d,
                          Select, Slider, Spinner, TextInput, Toggle)
from bokeh.plotting import figure

from ccpp_cosim.console.access import HEARTBEAT_PERIOD
from ccpp_cosim.console.commands import (JOG_PULSES_MAX, KNOB_RANGE_V, PULSE_RATE_MAX,
                                         RPM_LIMIT, SIDE_FORCE_LIMIT, THRUST_LIMIT,
                                         ConsoleInputError, checked)
from ccpp_cosim.console.session import ConsoleSession
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.linkage.kinematics import forward
from ccpp_cosim.linkage.settings import SETTING_LIMITS_DEG, SETTING_NAMES

REFRESH_MS = 50            # ms between page refreshes (20 Hz)
POINTS_PER_REFRESH = 4     # at most this many new points per series per refresh
#: Refreshes sent and not yet drawn by the page: beyond this the server waits (a page that
#: cannot keep up gets fewer, larger refreshes instead of a growing backlog), at most 1 s.
IN_FLIGHT = 2
PLOT_SECONDS = 6.0         # s of wall time the plots show at real time
ROLLOVER = int(POINTS_PER_REFRESH * 1000 / REFRESH_MS * PLOT_SECONDS)  # points kept per series
SPEEDS = ("0.25", "0.5", "1", "2", "5", "10")

# Escape or the space bar (outside text fields) is the emergency stop; the heartbeat tells the
# console the page is alive. First: Bokeh (3.9) rewrites every renderer's position style sheet
# at every paint, the same text mostly, and each rewrite makes the browser work out the page's
# styles again at the renderer's next colour lookup (measured: 410 style recalculations a
# second at 18 updates, 42 with a sheet left alone when its text is the same).
_PAGE_JS = """
const dom = Bokeh.require ? Bokeh.require("core/dom") : null
const sheet = dom && dom.InlineStyleSheet ? dom.InlineStyleSheet.prototype : null
if (sheet && !sheet.__ccpp_same_kept) {
  const update = sheet._update
  sheet._update = function (css) { if (this.el.textContent !== css) update.call(this, css) }
  sheet.__ccpp_same_kept = true
}
setInterval(() => { heartbeat.value = String(Date.now()) }, period_ms)
document.addEventListener('keydown', (e) => {
  const field = (e.composedPath()[0] || {}).tagName
  const typing = field === 'INPUT' || field === 'TEXTAREA'
  if (e.key === 'Escape' || (e.key === ' ' && !typing)) {
    key.value = 'estop ' + Date.now()
    e.preventDefault()
  }
}, true)
"""

# The texts that change at every refresh (status line, reached settings, rig line, message)
# are written by the page into their Divs' own elements: a change of a Div's ``text`` makes
# Bokeh render the Div anew and lay out the whole document again, every plot with it (measured:
# the larger part of the page's time at 20 refreshes a second).
_READOUT_JS = """
const data = readout.data
const views = window.__ccpp_display_views ??= new Map()   // finding a view walks them all
for (let k = 0; k < displays.length; k++) {
  let view = views.get(displays[k].id)
  if (view == null || !view.el.isConnected) {
    view = Bokeh.index.find_one(displays[k])
    views.set(displays[k].id, view)
  }
  const text = data[names[k]][0]
  if (view != null && view.markup_el != null && view.markup_el.innerHTML !== text)
    view.markup_el.innerHTML = text
}
"""


_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")
_KEY_HEIGHT = 30
_KEY_STYLE = {"font-size": "11px", "line-height": "1.25"}


def _is_demand(signal: str) -> bool:
    return "target" in signal or "reference" in signal or signal.endswith("_cmd")


def _key(signals: list[str], width: int) -> Div:
    """A plot's key as a fixed piece of HTML under it: a Bokeh legend is laid out and drawn
    anew with every new sample (measured: a fifth of the page's time)."""
    entries = (f'<span style="color:{_COLORS[k % len(_COLORS)]}">'
               f'{"- -" if _is_demand(s) else "—"} {s.split(".")[1]}</span>'
               for k, s in enumerate(signals))
    return Div(text=" &nbsp;".join(entries), width=width, height=_KEY_HEIGHT, styles=_KEY_STYLE)

# On each stream: acknowledge it (the server sends at most IN_FLIGHT ahead) and set the time
# plots' ranges: the span of the samples kept, each plot's values with a margin.
_STREAMED_JS = """
const data = source.data
const t = data.t
const n = t.length
if (n == 0) return
drawn.value = String(data.refresh[n - 1])
time_range.setv({start: t[0], end: Math.max(t[n - 1], t[0] + 1e-3)})
for (let k = 0; k < value_ranges.length; k++) {
  let low = Infinity, high = -Infinity
  for (const name of columns[k]) {
    const values = data[name]
    for (let i = 0; i < n; i++) {
      const v = values[i]
      if (v < low) low = v
      if (v > high) high = v
    }
  }
  if (!(low <= high)) { low = -1; high = 1 }
  const margin = high > low ? 0.05 * (high - low) : Math.max(1e-3, 0.05 * Math.abs(high))
  value_ranges[k].setv({start: low - margin, end: high + margin})
}
"""


def _reached(l_measured: tuple[float, float, float]) -> tuple[float, ...] | None:
    try:
        return forward(l_measured)
    except Exception:  # noqa: BLE001 - out of reach or not finite: shown as unknown
        return None


class Panel:
    """The widgets, plots and callbacks of one page."""

    def __init__(self, doc: Document, session: ConsoleSession) -> None:
        self.doc = doc
        self.session = session
        self.client = doc.session_context.id if doc.session_context else "page"
        self.controlling = session.seat.claim(self.client)
        self._syncing = False
        self._seen = max(0, session.ring.written - session.ring.capacity)
        self._sent = 0            # refreshes sent; the page reports the last it drew
        self._sent_at = 0.0
        self._messages_shown = len(session.messages)
        self._last_state: dict[str, Any] = {}
        self._controls: list[Any] = []
        self._build()
        doc.add_periodic_callback(self.refresh, REFRESH_MS)
        doc.on_session_destroyed(lambda _context: session.seat.release(self.client))

    # ------------------------------------------------------------------ commands

    def send(self, name: str, values: dict[str, Any] | None = None) -> None:
        if self._syncing:
            return
        try:
            action = checked(name, values, self.client)
        except ConsoleInputError as error:
            self._say("message", f"refused: {error}")
        else:
            self._say("message", self.session.submit(action) or f"{name}: sent")
        self._publish()

    def _control(self, widget: Any) -> Any:
        self._controls.append(widget)
        return widget

    # ------------------------------------------------------------------ layout

    def _build(self) -> None:
        session = self.session
        # Texts that change as the run goes have a fixed size: a change of size would lay the
        # whole page out again at every refresh.
        self.status = Div(text="", name="status", width=1250, height=22,
                          styles={"font-family": "monospace"})
        self.message = Div(text="", name="message", width=1250, height=20)
        self.arm = self._control(Button(label="ARM", button_type="success", name="arm",
                                        width=90))
        self.disarm = self._control(Button(label="DISARM", button_type="warning",
                                           name="disarm", width=90))
        self.estop = self._control(Button(label="EMERGENCY STOP (Esc / space)",
                                          button_type="danger", name="estop", width=260,
                                          height=46))
        self.arm.on_click(lambda: self.send("arm"))
        self.disarm.on_click(lambda: self.send("disarm"))
        self.estop.on_click(lambda: self.send("estop"))
        self.take = Button(label="take control", name="take", visible=not self.controlling)
        self.take.on_click(self._take_control)
        self.pause = self._control(Toggle(label="pause", name="pause",
                                          active=session.pacer.paused, width=80))
        self.pause.on_change("active", lambda _a, _o, new: self.send(
            "pause" if new else "resume"))
        self.single = self._control(Button(label="step", name="single_step", width=60))
        self.single.on_click(lambda: self.send("single_step"))
        self.speed = self._control(Select(title="", value=self._speed_label(),
                                          options=list(SPEEDS), name="speed", width=70))
        self.speed.on_change("value", lambda _a, _o, new: self.send("speed",
                                                                    {"factor": float(new)}))
        self.stop = self._control(Button(label="stop and save", name="stop", width=110))
        self.stop.on_click(lambda: self.send("stop"))
        if session.hil:
            for widget in (self.pause, self.single, self.speed):
                widget.visible = False
        self.heartbeat = TextInput(value="", visible=False, name="heartbeat")
        self.heartbeat.on_change("value", lambda _a, _o, _n: session.seat.heard(self.client))
        self.drawn = TextInput(value="0", visible=False, name="drawn")
        self.key = TextInput(value="", visible=False, name="key")
        self.key.on_change("value", lambda _a, _o, _n: self.send("estop"))
        self.doc.js_on_event(DocumentReady, CustomJS(
            args={"heartbeat": self.heartbeat, "key": self.key,
                  "period_ms": int(1000 * HEARTBEAT_PERIOD)}, code=_PAGE_JS))
        bar = row(self.estop, self.arm, self.disarm, self.pause, self.single, self.speed,
                  self.stop, self.take, self.heartbeat, self.key, self.drawn)
        controls = row(self._pitch_controls(), self._speed_controls(), self._vector_controls())
        self.doc.add_root(column(bar, self.status, self.message, controls, self._plots(),
                                 name="panel"))
        self.doc.title = f"ccpp-cosim console: {session.system.name}"
        for model in self.doc.models:  # a class per name: the browser tests find them by it
            if model.name and hasattr(model, "css_classes"):
                model.css_classes = [*model.css_classes, f"ccpp-{model.name}"]
        self._displays = {"status": self.status, "message": self.message, "rig": self.rig,
                          **{f"reached_{s}": self.reached[s] for s in SETTING_NAMES}}
        self._texts = {name: div.text for name, div in self._displays.items()}
        self.readout = ColumnDataSource({name: [text] for name, text in self._texts.items()})
        self.readout.js_on_change("data", CustomJS(
            args={"readout": self.readout, "names": list(self._displays),
                  "displays": list(self._displays.values())}, code=_READOUT_JS))
        self.doc.add_root(self.readout)  # a model of the page only if the document holds it
        self._set_enabled()
        self.refresh()
        for name, div in self._displays.items():  # the page's first picture has them
            div.text = self._texts[name]

    def _say(self, display: str, text: str) -> None:
        self._texts[display] = text

    def _publish(self) -> None:
        """The displays' texts to the page, if any changed (one small message)."""
        if any(self.readout.data[name][0] != text for name, text in self._texts.items()):
            self.readout.data = {name: [text] for name, text in self._texts.items()}

    def _speed_label(self) -> str:
        speed = self.session.pacer.speed
        return f"{speed:g}" if f"{speed:g}" in SPEEDS else "1"

    def _pitch_controls(self) -> Any:
        self.pitch_mode = self._control(RadioButtonGroup(labels=["automatic", "manual"],
                                                         active=0, name="pitch_mode"))
        self.pitch_mode.on_change("active", lambda _a, _o, new: self.send(
            "pitch_mode", {"manual": new == 1}))
        self.sliders: dict[str, Slider] = {}
        self.reached: dict[str, Div] = {}
        rows = []
        for setting, limit in zip(SETTING_NAMES, SETTING_LIMITS_DEG):
            slider = self._control(Slider(start=-limit, end=limit, value=0.0, step=0.1,
                                          title=f"{setting} [deg] (linkage: ±{limit:g})",
                                          name=f"slider_{setting}", width=240))
            slider.on_change("value_throttled", self._setting_callback(setting))
            self.sliders[setting] = slider
            self.reached[setting] = Div(text="reached —", name=f"reached_{setting}",
                                        width=110, height=20)
            rows.append(row(slider, self.reached[setting]))
        jogs = []
        self.jog_widgets: dict[int, tuple[Spinner, RadioButtonGroup, Spinner, Button]] = {}
        for j in (1, 2, 3):
            pulses = self._control(Spinner(title=f"actuator {j}: pulses", low=1,
                                           high=JOG_PULSES_MAX, step=1, value=100, width=110,
                                           name=f"jog_pulses_{j}"))
            direction = self._control(RadioButtonGroup(labels=["extend", "retract"],
                                                       active=0, name=f"jog_dir_{j}"))
            rate = self._control(Spinner(title="rate [pulse/s]", low=1, high=PULSE_RATE_MAX,
                                         step=100, value=2000, width=110,
                                         name=f"jog_rate_{j}"))
            go = self._control(Button(label="jog", name=f"jog_{j}", width=50))
            go.on_click(self._jog_callback(j))
            self.jog_widgets[j] = (pulses, direction, rate, go)
            jogs.append(row(pulses, direction, rate, go))
        return column(Div(text="<b>Pitch</b>"), self.pitch_mode, *rows,
                      Div(text="manual jog"), *jogs)

    def _setting_callback(self, setting: str) -> Callable[..., None]:
        return lambda _a, _o, new: self.send("setting", {"name": setting, "deg": new})

    def _jog_callback(self, j: int) -> Callable[[], None]:
        def jog() -> None:
            pulses, direction, rate, _ = self.jog_widgets[j]
            self.send("jog", {"actuator": j, "pulses": pulses.value,
                              "direction": 1 if direction.active == 0 else -1,
                              "rate": rate.value})
        return jog

    def _speed_controls(self) -> Any:
        self.speed_mode = self._control(RadioButtonGroup(labels=["automatic rpm",
                                                                 "manual knob"],
                                                         active=0, name="speed_mode"))
        self.speed_mode.on_change("active", lambda _a, _o, new: self.send(
            "speed_mode", {"manual": new == 1}))
        self.rpm = self._control(Spinner(title="desired speed [rpm]", low=-RPM_LIMIT,
                                         high=RPM_LIMIT, step=10, value=0, width=150,
                                         name="rpm"))
        self.rpm.on_change("value", lambda _a, _o, new: self.send("rpm", {"rpm": new}))
        self.knob = self._control(Slider(start=KNOB_RANGE_V[0], end=KNOB_RANGE_V[1],
                                         value=0.0, step=0.01, width=220, name="knob",
                                         title="amplifier reference knob [V]"))
        self.knob.on_change("value_throttled", lambda _a, _o, new: self.send(
            "knob", {"volts": new}))
        gains = self.session.state.gains
        self.gains = {}
        for key, parameter, unit in (("kp", "speed_kp", "V/rpm"), ("ki", "speed_ki",
                                                                     "V/(rpm s)"),
                                     ("kd", "speed_kd", "V s/rpm")):
            spinner = self._control(Spinner(title=f"{key} [{unit}]", low=0, step=1e-4,
                                            value=gains[parameter], width=110,
                                            format="0.[0000]", name=f"gain_{key}"))
            spinner.on_change("value", self._gain_callback(key))
            self.gains[key] = spinner
        return column(Div(text="<b>Speed</b>"), self.speed_mode, self.rpm, self.knob,
                      Div(text="speed PID"), row(*self.gains.values()))

    def _gain_callback(self, key: str) -> Callable[..., None]:
        return lambda _a, _o, new: self.send("gains", {key: new})

    def _vector_controls(self) -> Any:
        self.allocation = self._control(Toggle(label="thrust-vector allocation",
                                               name="allocation", width=200))
        self.allocation.on_change("active", lambda _a, _o, new: self.send(
            "allocation", {"on": new}))
        self.thrust = self._control(Spinner(title="axial thrust [N]", low=-THRUST_LIMIT,
                                            high=THRUST_LIMIT, step=1, value=0, width=120,
                                            name="thrust"))
        self.thrust.on_change("value", lambda _a, _o, new: self.send("thrust",
                                                                     {"newtons": new}))
        self.side_magnitude = self._control(Spinner(title="side force [N]", low=0,
                                                    high=SIDE_FORCE_LIMIT, step=0.5, value=0,
                                                    width=100, name="side_magnitude"))
        self.side_direction = self._control(Spinner(title="direction [deg]", low=-360,
                                                    high=360, step=15, value=0, width=100,
                                                    name="side_direction"))
        for spinner in (self.side_magnitude, self.side_direction):
            spinner.on_change("value", lambda _a, _o, _n: self._send_side_force())
        limit = 10.0
        pad = figure(width=200, height=200, x_range=(-limit, limit), y_range=(-limit, limit),
                     title="side-force pad (F_y, F_z) [N]", tools="", toolbar_location=None,
                     name="side_pad")
        for radius in (2.5, 5.0, 7.5, 10.0):
            angles = np.linspace(0, 2 * math.pi, 73)
            pad.line(radius * np.cos(angles), radius * np.sin(angles), color="#cccccc")
        self.pad_point = ColumnDataSource({"x": [0.0], "y": [0.0]})
        pad.scatter("x", "y", source=self.pad_point, size=10, color="firebrick")
        pad.on_event(Tap, self._pad_tap)
        return column(Div(text="<b>Thrust vector</b>"), self.allocation, self.thrust,
                      row(self.side_magnitude, self.side_direction), pad)

    def _pad_tap(self, event: Tap) -> None:
        if not self.session.seat.holds(self.client):
            return
        magnitude = min(math.hypot(event.x, event.y), SIDE_FORCE_LIMIT)
        direction = math.degrees(math.atan2(event.y, event.x))
        self._syncing = True
        try:
            self.side_magnitude.value = round(magnitude, 2)
            self.side_direction.value = round(direction, 1)
        finally:
            self._syncing = False
        self._send_side_force()

    def _send_side_force(self) -> None:
        self.send("side_force", {"magnitude": self.side_magnitude.value,
                                 "direction_deg": self.side_direction.value})

    def _plots(self) -> Any:
        signals = set(self.session.signals)
        panels = [
            ("speed [rpm]", ["controller.speed_reference_rpm", "controller.hall_speed_rpm",
                             "bldc.speed_rpm"]),
            ("actuators [in]: target (dashed), measured",
             [f"controller.L_target_{j}" for j in (1, 2, 3)]
             + [f"controller.L_measured_{j}" for j in (1, 2, 3)]),
            ("blade settings [deg]", ["linkage.collective", "linkage.cyclic1",
                                      "linkage.cyclic2"]),
            ("motor: current [A], reference [V]", ["bldc.i_dc", "controller.v_ref"]),
            ("thrust [N], torque [N m]", ["propeller.thrust_mean", "controller.thrust_cmd",
                                          "propeller.torque_mean"]),
        ]
        polar_signals = ["propeller.force_y_mean", "propeller.force_z_mean",
                         "controller.force_y_cmd", "controller.force_z_cmd"]
        self.plotted = [s for s in self.session.signals
                        if s in polar_signals or any(s in wanted for _, wanted in panels)]
        self.source = ColumnDataSource({"t": [], "refresh": [],
                                        **{s: [] for s in self.plotted}})
        self._streamed = ["t", *self.plotted]
        self._streamed_columns = [0] + [2 + self.session.signals.index(s) for s in self.plotted]
        # The time plots' ranges are set by the page as the samples arrive (the span they
        # cover, and each plot's values): Bokeh's auto ranges change during the paint and so
        # paint every plot a second time.
        time_range = Range1d(0.0, 1.0, syncable=False)
        value_ranges = [Range1d(-1.0, 1.0, syncable=False) for _ in panels]
        figures, keys, plotted_per_panel = [], [], []
        for (title, wanted), value_range in zip(panels, value_ranges):
            present = [s for s in wanted if s in signals]
            plotted_per_panel.append(present)
            plot = figure(height=190, width=420, title=title, tools="", toolbar_location=None,
                          x_range=time_range, y_range=value_range, output_backend="canvas",
                          name=f"plot_{len(figures)}")
            for k, signal in enumerate(present):
                plot.line("t", signal, source=self.source, color=_COLORS[k % len(_COLORS)],
                          line_dash="dashed" if _is_demand(signal) else "solid")
            if not present:
                plot.title.text = f"{title}: not measured here"
            figures.append(plot)
            keys.append(_key(present, plot.width))
        polar = figure(height=190, width=220, title="side force F_y, F_z [N]",
                       match_aspect=True, tools="", toolbar_location=None, name="plot_polar")
        for radius in (2.5, 5.0):
            angles = np.linspace(0, 2 * math.pi, 73)
            polar.line(radius * np.cos(angles), radius * np.sin(angles), color="#dddddd")
        if {"propeller.force_y_mean", "propeller.force_z_mean"} <= signals:
            polar.line("propeller.force_y_mean", "propeller.force_z_mean", source=self.source,
                       color=_COLORS[0])
        polar.scatter("controller.force_y_cmd", "controller.force_z_cmd", source=self.source,
                      color=_COLORS[1], size=3)
        figures.append(polar)
        keys.append(Div(text=f'<span style="color:{_COLORS[0]}">— force (mean)</span> '
                             f'<span style="color:{_COLORS[1]}">• demand</span>',
                        width=polar.width, height=_KEY_HEIGHT, styles=_KEY_STYLE))
        self.rig = Div(text="", name="rig", width=1250, height=20,
                       styles={"font-family": "monospace"})
        # Ranges the page changes are not sent back to the server: they were 110 patches a
        # second, each answered, each taking the interpreter lock from the stepping thread.
        polar.x_range.syncable = polar.y_range.syncable = False
        self.source.js_on_change("streaming", CustomJS(
            args={"drawn": self.drawn, "source": self.source, "time_range": time_range,
                  "value_ranges": value_ranges, "columns": plotted_per_panel},
            code=_STREAMED_JS))
        cells = [column(plot, key) for plot, key in zip(figures, keys)]
        return column(row(*cells[0:3]), row(*cells[3:6]), self.rig)

    # ------------------------------------------------------------------ control seat

    def _take_control(self) -> None:
        self.controlling = self.session.seat.claim(self.client)
        self._say("message", "you control the console" if self.controlling
                  else "another client controls the console")
        self._publish()
        self._set_enabled()

    def _set_enabled(self) -> None:
        for widget in self._controls:
            widget.disabled = not self.controlling
        self.take.visible = not self.controlling

    # ------------------------------------------------------------------ refresh

    def refresh(self) -> None:
        session = self.session
        controlling = session.seat.holds(self.client)
        if controlling != self.controlling:
            self.controlling = controlling
            self._set_enabled()
        now = time.monotonic()
        if self._sent - int(self.drawn.value or 0) > IN_FLIGHT and now - self._sent_at < 1.0:
            return
        rows, self._seen, _missed = session.ring.since(self._seen)
        if len(rows):
            self._sent += 1
            self._sent_at = now
            stride = max(1, math.ceil(len(rows) / POINTS_PER_REFRESH))
            picked = rows[len(rows) - 1::-stride][::-1]
            # Lists, not arrays: Bokeh sends each array as a websocket frame of its own (30 a
            # refresh), a list inside the message's one JSON text.
            new = dict(zip(self._streamed, picked[:, self._streamed_columns].T.tolist()))
            new["refresh"] = [self._sent] * len(picked)
            self.source.stream(new, rollover=ROLLOVER)
            self._show(rows[-1])
            self._publish()
        self._sync_controls()

    def _value(self, latest: np.ndarray, signal: str) -> float | None:
        if signal not in self.session.signals:
            return None
        return float(latest[2 + self.session.signals.index(signal)])

    def _show(self, latest: np.ndarray) -> None:
        session = self.session
        status = session.status()
        state = ("E-STOP" if status["estopped"] else "ARMED" if status["armed"]
                 else "disarmed")
        pacing = status["pacing"]
        run = "HIL, real time" if session.hil else (
            "paused" if status["paused"] else f"simulation at {status['speed']:g}x")
        ended = "" if status["running"] else " | run ended" + (
            f": {status['error']}" if status["error"] else "")
        role = "you control" if self.controlling else "read-only"
        self._say("status", f"<b>t = {latest[0]:.3f} s</b> | {state} | {run} | {role} | "
                  f"overruns {pacing.late_steps} of {pacing.steps} steps (worst "
                  f"{1e3 * pacing.worst_lateness:.1f} ms){ended}")
        measured = [self._value(latest, f"controller.L_measured_{j}") for j in (1, 2, 3)]
        reached = _reached(tuple(measured)) if None not in measured else None
        for k, setting in enumerate(SETTING_NAMES):
            self._say(f"reached_{setting}", "reached —" if reached is None
                      else f"reached {reached[k]:.2f}°")
        if session.hil:
            rig_state = self._value(latest, "rig.rig_state")
            name = RigState(int(rig_state)).name if rig_state is not None else "?"
            values = {s: self._value(latest, f"rig.{s}") for s in
                      ("round_trip", "link_failed_steps", "link_crc_errors", "link_timeouts",
                       "fault_flags")}
            self._say("rig", f"rig {name} | round trip {1e3 * (values['round_trip'] or 0):.2f}"
                      f" ms | missed steps {values['link_failed_steps']:.0f} | timeouts "
                      f"{values['link_timeouts']:.0f} | CRC errors "
                      f"{values['link_crc_errors']:.0f} | faults {values['fault_flags']:.0f}")
        else:
            pulses = [self._value(latest, f"linkage.pulses_{j}") for j in (1, 2, 3)]
            counts = ", ".join("—" if p is None else f"{p:.0f}" for p in pulses)
            self._say("rig", f"simulated rig | actuator positions [pulse] {counts}")
        if len(session.messages) > self._messages_shown:
            self._messages_shown = len(session.messages)
            self._say("message", session.messages[-1])

    def _sync_controls(self) -> None:
        """Show the operator state as it is (after another client's, a disarm's or an
        emergency stop's changes), without sending it back."""
        state = self.session.state
        wanted = {
            (self.pitch_mode, "active"): 1 if state.pitch_manual else 0,
            (self.speed_mode, "active"): 1 if state.speed_manual else 0,
            (self.rpm, "value"): state.setpoint_rpm,
            (self.knob, "value"): state.knob_V,
            (self.allocation, "active"): state.allocation_on,
            (self.thrust, "value"): state.thrust_N,
            (self.side_magnitude, "value"): state.side_force_N,
            (self.side_direction, "value"): state.side_direction_deg,
            (self.pause, "active"): self.session.pacer.paused,
            **{(self.sliders[s], "value"): v for s, v in state.settings_deg.items()},
            **{(self.gains[k], "value"): state.gains[p] for k, p in
               (("kp", "speed_kp"), ("ki", "speed_ki"), ("kd", "speed_kd"))},
        }
        self._syncing = True
        try:
            for (widget, prop), value in wanted.items():
                key = f"{widget.name}.{prop}"
                if self._last_state.get(key) != value:
                    self._last_state[key] = value
                    if getattr(widget, prop) != value:
                        setattr(widget, prop, value)
            angle = math.radians(state.side_direction_deg)
            point = {"x": [state.side_force_N * math.cos(angle)],
                     "y": [state.side_force_N * math.sin(angle)]}
            if self.pad_point.data["x"] != point["x"] or self.pad_point.data["y"] != point["y"]:
                self.pad_point.data = point
        finally:
            self._syncing = False


def make_document(session: ConsoleSession) -> Callable[[Document], None]:
    """Bokeh's application function: a panel for every page that opens."""
    return lambda doc: Panel(doc, session) and None
