"""An open EPANET hydraulic solver on a wntr model, for repeated snapshots at t = 0.

wntr's ``EpanetSimulator`` writes the whole input file, runs EPANET and reads its binary
output for every snapshot (about 0.1 s on a network of a thousand links). A caller that
changes one setting and solves again many times (the coupled pilot-valve equilibrium of
``hydronet.steady``) opens one :class:`EpanetSession` instead: the input is written once,
EPANET's toolkit (the library wntr ships) keeps it open, a setting is changed in place and
the hydraulics are solved again from the previous solution's flows (a warm start; EPANET
converges to the same tolerance). :meth:`EpanetSession.advance_to` instead runs the
input's extended period to a time of it (``hydronet.steady(net, at=...)``). Values cross
in SI: heads [m], flows [m³/s].
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import tempfile
from dataclasses import dataclass

import numpy as np

# EPANET 2.2 toolkit codes (epanet2_enums.h)
EN_ELEVATION, EN_DEMAND, EN_HEAD = 0, 9, 10
EN_DIAMETER, EN_INITSTATUS, EN_INITSETTING, EN_FLOW, EN_SETTING, EN_STATE = 0, 4, 5, 8, 12, 16
EN_DURATION, EN_HYDSTEP = 0, 1  # time parameters [s]
EN_TRIALS, EN_ACCURACY = 0, 1
EN_NODECOUNT, EN_LINKCOUNT = 0, 2
EN_ITERATIONS = 0
EN_TCV = 7
EN_UNCONDITIONAL = 0
EN_NOSAVE = 0  # EN_initH flag: keep the previous flows as the starting point, save nothing
UNBALANCED = 1  # warning code of EN_runH: trials used up without converging
# EPANET's link status codes (its binary output and EN_STATE) -> hydronet's (as wntr maps
# them): 0 closed (XHEAD, TEMPCLOSED, CLOSED), 1 open (OPEN, XFLOW, XFCV, XPRESSURE ...),
# 2 active (ACTIVE)
STATUS_MAP = {0: 0, 1: 0, 2: 0, 3: 1, 4: 2}


class EpanetError(RuntimeError):
    """EPANET refused the input or failed to solve it; ``code`` is its error number and
    ``report`` the path of its report file (valid until the session closes); ``time`` [s]
    where an extended-period run stopped short (code 0)."""

    def __init__(self, code: int, report: str, time: int | None = None):
        super().__init__(f"EPANET error {code}" if code else
                         f"EPANET stopped its extended-period run at t = {time} s")
        self.code = code
        self.report = report
        self.time = time


@dataclass
class Snapshot:
    """A solved state in SI, arrays in EPANET's node and link order (``node_ids``,
    ``link_ids``): head [m], demand [m³/s], flow [m³/s], status (0/1/2)."""

    node_ids: list
    link_ids: list
    head: np.ndarray
    demand: np.ndarray
    flow: np.ndarray
    status: np.ndarray


class EpanetSession:
    """One wntr model open in EPANET's toolkit (use as a context manager; ``close`` removes
    its files). ``accuracy`` and ``trials`` override the model's [OPTIONS] when given.

    Raises :class:`EpanetError` when EPANET refuses the input."""

    def __init__(self, wn, accuracy: float | None = None, trials: int | None = None):
        # deferred: heavy optional import (wntr; only extended periods and pilot valves)
        import wntr
        from wntr.epanet.toolkit import ENepanet

        self._tmp = tempfile.TemporaryDirectory(prefix="hydronet-epanet-")
        prefix = os.path.join(self._tmp.name, "steady")
        self.report = prefix + ".rpt"
        units = wn.options.hydraulic.inpfile_units
        wntr.network.io.write_inpfile(wn, prefix + ".inp", units=units, version=2.2)
        self._en = ENepanet(version=2.2)
        self._lib = self._en.ENlib
        self._ph = self._en._project
        self._open_h = False
        self._lib.EN_createproject(ctypes.byref(self._ph))
        self._created = True
        self._value = ctypes.c_double()
        try:
            self._open(prefix, accuracy, trials)
        except EpanetError:  # close EPANET (its scratch files go) but keep the report
            self._created = False
            with contextlib.suppress(Exception):
                self._lib.EN_close(self._ph)
                self._lib.EN_deleteproject(self._ph)
            raise
        self.iterations = 0  # EPANET's trials in the last solve
        self.unbalanced = False  # the last solve used up its trials

    def _open(self, prefix: str, accuracy: float | None, trials: int | None) -> None:
        # deferred: heavy optional import (wntr)
        from wntr.epanet.util import FlowUnits

        self._check(self._lib.EN_open(self._ph, (prefix + ".inp").encode("latin-1"),
                                      self.report.encode("latin-1"),
                                      (prefix + ".bin").encode("latin-1")))
        code = ctypes.c_int()
        self._check(self._lib.EN_getflowunits(self._ph, ctypes.byref(code)))
        self._flow_units = FlowUnits(code.value)
        self._flow_si = FlowUnits(code.value).factor  # m³/s per EPANET flow unit
        self._length_si = 1.0 if FlowUnits(code.value).is_metric else 0.3048  # m per unit
        if accuracy is not None:
            self._check(self._lib.EN_setoption(self._ph, EN_ACCURACY,
                                               ctypes.c_double(accuracy)))
        if trials is not None:
            self._check(self._lib.EN_setoption(self._ph, EN_TRIALS,
                                               ctypes.c_double(float(trials))))

    # ---------------------------------------------------------------- plumbing
    def _check(self, code: int) -> int:
        """EPANET's return code: warnings (< 100) pass, errors raise EpanetError."""
        if code >= 100:
            raise EpanetError(code, self.report)
        return code

    def __enter__(self) -> EpanetSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close EPANET (it deletes its scratch files) and remove the session's folder."""
        if getattr(self, "_created", False):
            with contextlib.suppress(Exception):  # best effort after a failure
                if self._open_h:
                    self._lib.EN_closeH(self._ph)
                self._lib.EN_close(self._ph)
                self._lib.EN_deleteproject(self._ph)
            self._created = False
        self._tmp.cleanup()

    # ---------------------------------------------------------------- look-ups
    def link_index(self, link_id: str) -> int:
        index = ctypes.c_int()
        self._check(self._lib.EN_getlinkindex(self._ph, link_id.encode("latin-1"),
                                              ctypes.byref(index)))
        return index.value

    def node_index(self, node_id: str) -> int:
        index = ctypes.c_int()
        self._check(self._lib.EN_getnodeindex(self._ph, node_id.encode("latin-1"),
                                              ctypes.byref(index)))
        return index.value

    def _link(self, index: int, code: int) -> float:
        self._check(self._lib.EN_getlinkvalue(self._ph, index, code,
                                              ctypes.byref(self._value)))
        return self._value.value

    def _node(self, index: int, code: int) -> float:
        self._check(self._lib.EN_getnodevalue(self._ph, index, code,
                                              ctypes.byref(self._value)))
        return self._value.value

    def head(self, node: int) -> float:
        """Head [m] at node index ``node`` after the last solve."""
        return self._node(node, EN_HEAD) * self._length_si

    def flow(self, link: int) -> float:
        """Flow [m³/s] (positive start -> end) in link index ``link`` after the last solve."""
        return self._link(link, EN_FLOW) * self._flow_si

    # ---------------------------------------------------------------- changes
    def make_tcv(self, link_id: str, loss_coefficient: float) -> int:
        """Turn link ``link_id`` into a throttle control valve of the same ends and
        diameter, no minor loss, of loss coefficient ``loss_coefficient`` [-] (its controls
        are deleted); returns its new index. EPANET re-creates the link last: every link
        after it in the old order moves down one index."""
        self._close_h()
        old = self.link_index(link_id)
        diameter = self._link(old, EN_DIAMETER)
        index = ctypes.c_int(old)
        self._check(self._lib.EN_setlinktype(self._ph, ctypes.byref(index), EN_TCV,
                                             EN_UNCONDITIONAL))
        self._check(self._lib.EN_setlinkvalue(self._ph, index.value, EN_DIAMETER,
                                              ctypes.c_double(diameter)))
        self.set_setting(index.value, loss_coefficient)
        return index.value

    def set_setting(self, link: int, value: float) -> None:
        """The initial setting of link index ``link`` (a TCV's loss coefficient [-])."""
        self._check(self._lib.EN_setlinkvalue(self._ph, link, EN_INITSETTING,
                                              ctypes.c_double(value)))

    def close_link(self, link: int) -> None:
        """Close link index ``link`` (its initial status; a later ``set_setting`` on a valve
        makes it active again)."""
        self._check(self._lib.EN_setlinkvalue(self._ph, link, EN_INITSTATUS,
                                              ctypes.c_double(0.0)))

    def _close_h(self) -> None:
        if self._open_h:
            self._check(self._lib.EN_closeH(self._ph))
            self._open_h = False

    # ---------------------------------------------------------------- solving
    def solve(self) -> None:
        """Solve the hydraulics at t = 0, starting from the previous solve's flows (the
        first solve from EPANET's own initial flows). Sets ``iterations`` and
        ``unbalanced``."""
        if not self._open_h:
            self._check(self._lib.EN_openH(self._ph))
            self._open_h = True
        self._check(self._lib.EN_initH(self._ph, EN_NOSAVE))
        t = ctypes.c_long()
        code = self._check(self._lib.EN_runH(self._ph, ctypes.byref(t)))
        self.unbalanced = code == UNBALANCED
        self._check(self._lib.EN_getstatistic(self._ph, EN_ITERATIONS,
                                              ctypes.byref(self._value)))
        self.iterations = int(self._value.value)

    def advance_to(self, time: int) -> None:
        """Run EPANET's extended-period hydraulics from t = 0 to ``time`` [s] (whole
        seconds) and stop there: patterns, controls, rules and tank levels act as in an
        EPANET run of the input, whose time steps are kept; only the step that would pass
        ``time`` is shortened to end on it (EPANET's duration is raised to ``time`` when
        shorter). Raises :class:`EpanetError` when EPANET stops before ``time`` (code 0:
        it halted, e.g. hydraulically unbalanced under ``Unbalanced STOP``). Sets
        ``unbalanced`` for the solution at ``time``."""
        self._close_h()
        value = ctypes.c_long()
        self._check(self._lib.EN_gettimeparam(self._ph, EN_DURATION, ctypes.byref(value)))
        if value.value < time:
            self._check(self._lib.EN_settimeparam(self._ph, EN_DURATION, ctypes.c_long(time)))
        self._check(self._lib.EN_gettimeparam(self._ph, EN_HYDSTEP, ctypes.byref(value)))
        step = value.value
        self._check(self._lib.EN_openH(self._ph))
        self._open_h = True
        self._check(self._lib.EN_initH(self._ph, EN_NOSAVE))
        now, dt = ctypes.c_long(), ctypes.c_long()
        while True:
            code = self._check(self._lib.EN_runH(self._ph, ctypes.byref(now)))
            if now.value >= time:
                break
            left = time - now.value
            if left < step:  # the last steps end on ``time`` (or on an earlier event)
                self._check(self._lib.EN_settimeparam(self._ph, EN_HYDSTEP,
                                                      ctypes.c_long(left)))
                step = left
            self._check(self._lib.EN_nextH(self._ph, ctypes.byref(dt)))
            if dt.value <= 0:
                raise EpanetError(0, self.report, now.value)
        if now.value != time:
            raise EpanetError(0, self.report, now.value)
        self.unbalanced = code == UNBALANCED

    def link_settings(self) -> np.ndarray:
        """Every link's current setting in EPANET's own units, in EPANET's link order (a
        pump's relative speed, a valve's pressure, flow or loss coefficient)."""
        count = ctypes.c_int()
        self._check(self._lib.EN_getcount(self._ph, EN_LINKCOUNT, ctypes.byref(count)))
        return np.array([self._link(i + 1, EN_SETTING) for i in range(count.value)])

    def link_states(self) -> np.ndarray:
        """Every link's EPANET status code (EN_STATE: 0 XHEAD, 1 TEMPCLOSED, 2 CLOSED,
        3 OPEN, 4 ACTIVE, 5 XFLOW, 6 XFCV, 7 XPRESSURE ...), in EPANET's link order."""
        count = ctypes.c_int()
        self._check(self._lib.EN_getcount(self._ph, EN_LINKCOUNT, ctypes.byref(count)))
        return np.array([int(self._link(i + 1, EN_STATE)) for i in range(count.value)])

    @property
    def flow_units(self):
        """EPANET's flow units of the input (wntr's ``FlowUnits``)."""
        return self._flow_units

    def snapshot(self) -> Snapshot:
        """Every node's head and demand and every link's flow and status after the last
        solve, in SI."""
        count = ctypes.c_int()
        self._check(self._lib.EN_getcount(self._ph, EN_NODECOUNT, ctypes.byref(count)))
        n_nodes = count.value
        self._check(self._lib.EN_getcount(self._ph, EN_LINKCOUNT, ctypes.byref(count)))
        n_links = count.value
        name = ctypes.create_string_buffer(64)
        nodes, links = [], []
        head, demand = np.empty(n_nodes), np.empty(n_nodes)
        flow, status = np.empty(n_links), np.empty(n_links, dtype=np.int64)
        for i in range(n_nodes):
            self._check(self._lib.EN_getnodeid(self._ph, i + 1, name))
            nodes.append(name.value.decode("latin-1"))
            head[i] = self._node(i + 1, EN_HEAD)
            demand[i] = self._node(i + 1, EN_DEMAND)
        for i in range(n_links):
            self._check(self._lib.EN_getlinkid(self._ph, i + 1, name))
            links.append(name.value.decode("latin-1"))
            flow[i] = self._link(i + 1, EN_FLOW)
            status[i] = STATUS_MAP.get(int(self._link(i + 1, EN_STATE)), 1)
        return Snapshot(nodes, links, head * self._length_si, demand * self._flow_si,
                        flow * self._flow_si, status)
