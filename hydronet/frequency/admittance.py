"""The sparse nodal admittance matrix Y(ω) of a whole network, linearised about its steady
state, and its solution at many frequencies.

Small-signal heads h' [m] at the unknown nodes and external flow injections q' [m³/s]
satisfy Y(ω) h' = q', every element adding the flows it draws from its nodes:

* pipe: its 2x2 nodal admittance from the transfer matrix (``elements.pipe``, seed eq. 13),
  friction linearised about the pipe's steady flow (or frequency-dependent);
* valve, pump, check valve: a conductance g (``elements.valve``/``elements.pump``) from the
  same loss law and Suter characteristic the transient uses, at the same steady state (the
  devices are built by ``network.two_ports``, as the transient's assembly builds them, so
  both views share one linearisation point: ``frequency.linear_point``); a zero slope
  (open check valve, loss-free valve) merges its two nodes, a shut device is left out;
* turbine (card model ``francis_turbine``): a conductance g = dQ/dH of its hill chart at
  its steady gate and synchronous speed (``elements.turbine.conductance``), a linear
  resistance 1/g at the operating point: the speed is held (the grid holds it) and the
  governor is not modelled;
* pilot-operated valve (card model ``pilot_fcv``/``pilot_prv``): the 2x2 frequency-dependent
  admittance ``elements.pilot_valve.nodal_admittance`` of its linearised dynamics;
* reservoir: fixed head (h' = 0, eliminated); tank: A_tank·s; fixed demand: nothing
  (q' = 0); emitter or orifice-type demand: dq/dh at its steady pressure.

The sparsity pattern is built once; each frequency only refills the values and factorises
(SuperLU).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from hydronet.elements import junction as junction_law
from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import pipe as pipe_law
from hydronet.elements import pump as pump_law
from hydronet.elements import registry
from hydronet.elements import surge_devices as sd_law
from hydronet.elements import turbine as turbine_law
from hydronet.elements import valve as valve_law
from hydronet.elements.junction import DEMAND_MODELS
from hydronet.elements.registry import JUNCTION, RESERVOIR, TANK
from hydronet.errors import InputError, ModelError
from hydronet.frequency.linear_point import linear_point
from hydronet.network.catalogue import device_parameters
from hydronet.network.model import Network
from hydronet.steady import SteadyState, steady
from hydronet.units import G

FIXED = -1  # index of a node whose head is fixed (a reservoir, or shorted to one)
ISOLATED = -2  # index of a node no open element reaches


class NetworkAdmittance:
    """Y(ω) of ``net`` about ``steady_state`` (computed when not given).

    Parameters
    ----------
    friction : {'steady', 'none', 'laminar', 'unsteady'}
        Pipe friction (``elements.pipe.series_impedance``). 'steady' linearises the loss
        law the transient steps, h_f = R Q|Q| with R fitted to each pipe's steady head loss
        (whatever the network's headloss formula): dh_f/dQ = 2 R |Q0|. The transient's
        names 'quasi-steady', 'zielke' and 'vardy-brown' mean 'steady', 'laminar' and
        'unsteady'.
    demand_model : {'fixed', 'orifice'}
        As in :class:`hydronet.Transient`: fixed demands draw no small-signal flow,
        orifice demands q = q0 sqrt(p/p0) draw dq/dh.
    viscosity : float
        Kinematic viscosity [m²/s] for the frequency-dependent friction models.
    without : iterable of link ids
        Links left out of Y (e.g. a valve, to see the network from its two nodes).
    shunts : dict node id -> callable
        Devices at nodes (surge tanks, air vessels, relief valves ...): each callable y(s)
        gives the flow [m³/s] the device draws per metre of head at complex frequency s
        [1/s]; ``elements.surge_devices.admittance_of(kind, ...)`` makes one. The devices
        placed on the network by its ``[TAGS]`` or sidecar are included without asking
        (``self.devices``, built from their cards as the transient builds them); a shunt
        at the same node replaces one.
    """

    def __init__(self, net: Network, steady_state: SteadyState | None = None,
                 friction: str = "steady", demand_model: str = "fixed",
                 viscosity: float = pipe_law.KINEMATIC_VISCOSITY, without=(),
                 shunts: dict | None = None):
        friction = pipe_law.FRICTION_ALIASES.get(friction, friction)
        if friction not in pipe_law.FREQUENCY_FRICTION:
            raise InputError(f"friction must be one of {pipe_law.FREQUENCY_FRICTION} (or "
                             f"the transient's {', '.join(pipe_law.FRICTION_ALIASES)}), "
                             f"got {friction!r}")
        if demand_model not in DEMAND_MODELS:
            raise InputError(f"demand_model must be one of {DEMAND_MODELS}, "
                             f"got {demand_model!r}")
        self.net = net
        self.state = steady(net) if steady_state is None else steady_state
        self.friction = friction
        self.viscosity = float(viscosity)
        self.without = frozenset(without)
        for link in self.without:
            net.link_kind(link)
        model = linear_point(net, self.state, demand_model)
        self.model = model  # the linearisation point (nodes, pipes, devices at the steady state)
        self._group = _merge_shorts(model, self._device_conductances(model))
        self._build(model, net)
        self._shunts = []
        self.devices = self._placed_devices(net)
        for node, admittance in {**self.devices, **(shunts or {})}.items():
            row = self.index(node)
            if row < 0:
                raise InputError(f"{net.name}: a device at {node!r}, a fixed-head node, "
                                 f"changes nothing")
            self._shunts.append((row, admittance))

    def _placed_devices(self, net: Network) -> dict:
        """The admittances of the surge devices placed on ``net`` by its ``[TAGS]`` or
        sidecar: each built from its card by the same ``build`` as the transient's and
        linearised by its own module (``surge_devices.small_signal``), at the steady head."""
        placed = {}
        for node, (card, overrides) in net.devices.items():
            where = f"{net.name}: device {card!r} at node {node!r}"
            kind, params = device_parameters(card, overrides, where)
            i = self.model.node_index[node]
            head = float(self.model.nodes.H[i])
            try:
                par, st = sd_law.build(kind, params, head, float(self.model.nodes.z[i]), 1.0,
                                       where)
            except ValueError as exc:
                raise InputError(str(exc)) from None
            placed[node] = _device_admittance(kind, par, st, head)
        return placed

    # ------------------------------------------------------------------ public
    @property
    def size(self) -> int:
        """Number of unknown heads (nodes after merging shorts and eliminating reservoirs)."""
        return self._n

    def index(self, node: str) -> int:
        """Row of ``node`` in Y, or FIXED for a fixed-head node; InputError if unknown,
        ModelError if no open element reaches it."""
        node = self.net.require_node(node)
        i = self._row[self.model.node_index[node]]
        if i == ISOLATED:
            raise ModelError(f"{self.net.name}: node {node!r} is isolated at the steady state "
                             f"(every link to it is closed)")
        return int(i)

    def matrix(self, freq: float) -> sp.csc_matrix:
        """Y at frequency ``freq`` [Hz] (> 0), a complex CSC matrix [m²/s]."""
        return self.matrix_s(2j * math.pi * float(freq))

    def matrix_s(self, s: complex) -> sp.csc_matrix:
        """Y at the complex Laplace variable ``s`` [1/s] (analytic continuation off the
        imaginary axis, for pole searches)."""
        s = complex(s)
        values = [self._const]
        if self._p_len.size:
            z = pipe_law.series_impedance(s, self._p_dia, self._p_R, self.friction,
                                          self._p_re, self.viscosity)
            ys, ym = pipe_law.nodal_admittance(s, self._p_len, self._p_dia, self._p_a, z)
            values.append(np.concatenate([ys, ys, ym, ym]))
        values.append(junction_law.tank_admittance(self._tank_area, s))
        for pilot in self._pilots:
            values.append(_pilot_stamp(pilot, s))
        data = self._scatter @ np.concatenate(values)
        y = sp.csc_matrix((data, self._indices, self._indptr), shape=(self._n, self._n))
        if self._shunts:
            rows = [r for r, _ in self._shunts]
            extra = [complex(f(s)) for _, f in self._shunts]
            y = (y + sp.csc_matrix((extra, (rows, rows)), shape=y.shape)).tocsc()
        return y

    def impedance_matrix(self, nodes, s: complex) -> np.ndarray:
        """Z (k, k) [s/m²] between ``nodes`` at complex s: head answers at the nodes to unit
        injections at each of them (rows, columns in the given order; 0 at fixed heads)."""
        rows = np.array([self.index(n) for n in nodes])
        rhs = np.zeros((self._n, len(rows)), dtype=complex)
        live = np.flatnonzero(rows >= 0)
        rhs[rows[live], live] = 1.0
        x = factorise(self.matrix_s(s)).solve(rhs)
        out = np.zeros((len(rows), len(rows)), dtype=complex)
        out[np.ix_(live, live)] = x[np.ix_(rows[live], live)]
        return out

    def solve(self, freq: float, rhs: np.ndarray) -> np.ndarray:
        """h' [m] at every unknown node for injections ``rhs`` [m³/s] (n,) or (n, k)."""
        return factorise(self.matrix(freq)).solve(np.asarray(rhs, dtype=complex))

    def injection(self, excite: str) -> np.ndarray:
        """Right-hand side of a unit excitation: a node id injects 1 m³/s there; a valve id
        opens that valve by a unit relative opening τ' (its flow changes by dQ/dτ at fixed
        heads, ``elements.valve.opening_sensitivity``)."""
        rhs = np.zeros(self._n, dtype=complex)
        if excite in self.net.nodes.index:
            i = self.index(excite)
            if i >= 0:
                rhs[i] = 1.0
            return rhs
        if excite in self._valve_excitation:
            u, d, dq_dtau = self._valve_excitation[excite]
            if u >= 0:
                rhs[u] -= dq_dtau
            if d >= 0:
                rhs[d] += dq_dtau
            return rhs
        if excite in self.net.valves.index:
            raise InputError(f"{self.net.name}: valve {excite!r} cannot be excited: it is shut "
                             f"or loss-free at the steady state (or pilot-operated)")
        raise InputError(f"{self.net.name}: excitation {excite!r} is neither a node nor a valve")

    # ------------------------------------------------------------------ build
    def _device_conductances(self, model) -> np.ndarray:
        g = np.zeros(len(model.device_ids))
        for j in range(len(model.device_ids)):
            kind = model.devices.type[j]
            if model.device_links[j] in self.without:
                g[j] = 0.0
            elif kind == registry.PILOT:
                g[j] = np.nan  # stamped by its own 2x2 admittance
            elif kind == registry.CHECK:
                g[j] = valve_law.check_valve_conductance(bool(model.devices.cvs[j]))
            elif kind == registry.VALVE:
                g[j] = valve_law.conductance(float(model.devices.k[j]), float(model.devices.Q[j]))
            elif kind == registry.TURBINE:
                dv = model.devices
                drop = float(model.nodes.H[dv.nu[j]] - model.nodes.H[dv.nd[j]])
                g[j] = turbine_law.conductance(float(dv.alpha[j]), drop, float(dv.tau[j]),
                                               float(dv.QR[j]), float(dv.HR[j]), dv.chart,
                                               int(dv.tab[j]))
            elif kind == registry.PUMP:
                if model.devices.cv[j] and not model.devices.cvs[j]:
                    g[j] = 0.0
                else:
                    dv = model.devices
                    qr = float(dv.QR[j])
                    g[j] = pump_law.conductance(float(dv.alpha[j]), float(dv.Q[j]) / qr, qr,
                                                float(dv.HR[j]), dv.suter_wh, int(dv.tab[j]))
        self._g = g
        return g

    def _build(self, model, net: Network) -> None:
        group = self._group
        n_nodes = len(model.node_ids)
        fixed = np.zeros(n_nodes, bool)
        fixed[group[model.nodes.type == RESERVOIR]] = True

        def stamp(u, d):
            """Entries of a two-port between model nodes u, d (group ids), in order
            (u,u), (d,d), (u,d), (d,u); fixed ends drop out (marked -1)."""
            gu, gd = group[u], group[d]
            fu, fd = fixed[gu], fixed[gd]
            return [(gu, gu, not fu), (gd, gd, not fd), (gu, gd, not (fu or fd)),
                    (gd, gu, not (fu or fd))]

        const_entries, const_values = [], []
        for j, g in enumerate(self._g):
            if g == 0.0 or math.isinf(g) or math.isnan(g):
                continue
            u, d = model.devices.nu[j], model.devices.nd[j]
            for (r, c, keep), v in zip(stamp(u, d), (g, g, -g, -g), strict=True):
                if keep:
                    const_entries.append((r, c))
                    const_values.append(v)
        for i in range(n_nodes):
            if model.nodes.type[i] == JUNCTION and model.nodes.ko0[i] > 0.0:
                gi = group[i]
                g = junction_law.orifice_conductance(float(model.nodes.ko0[i]),
                                                     float(model.nodes.H[i] - model.nodes.z[i]))
                if g > 0.0 and not fixed[gi]:
                    const_entries.append((gi, gi))
                    const_values.append(g)
        # pipes
        pipe_ids = model.pipe_ids
        pipes = net.pipes.loc[pipe_ids]
        flows = self.state.flow.reindex(pipe_ids).to_numpy(dtype=float)
        hf = model.pipes.R * flows * np.abs(flows)  # R is the whole pipe's h_f/(Q|Q|)
        exponent = pipe_law.TRANSIENT_LOSS_EXPONENT  # the law the transient steps
        length = pipes["length"].to_numpy(dtype=float)
        dia = pipes["diameter"].to_numpy(dtype=float)
        r_lin = pipe_law.linearised_resistance(hf, flows, length, exponent, diameter=dia,
                                               viscosity=self.viscosity)
        reynolds = 4.0 * np.abs(flows) / (math.pi * dia * self.viscosity)
        pipe_entries = [[], [], [], []]
        keep_pipe = np.zeros((4, len(pipe_ids)), bool)
        for i in range(len(pipe_ids)):
            for k, (r, c, keep) in enumerate(stamp(model.pipes.nu[i], model.pipes.nd[i])):
                pipe_entries[k].append((r, c))
                keep_pipe[k, i] = keep and pipe_ids[i] not in self.without
        tank_nodes = [i for i in range(n_nodes) if model.nodes.type[i] == TANK
                      and not fixed[group[i]]]
        self._tank_area = np.array([model.nodes.area[i] for i in tank_nodes])
        tank_entries = [(group[i], group[i]) for i in tank_nodes]
        pilots, pilot_entries, pilot_keep = [], [], []
        for j, did in enumerate(model.device_ids):
            if model.devices.type[j] != registry.PILOT or model.device_links[j] in self.without:
                continue
            if not hasattr(pilot_law, "nodal_admittance"):
                raise ModelError(f"{net.name}: pilot valve {did!r}: its linearisation "
                                 f"(pilot_valve.nodal_admittance) is not available yet")
            u, d = int(model.devices.nu[j]), int(model.devices.nd[j])
            k = int(model.devices.pilot[j])
            par = model.pilots.par[k]
            p1 = float(pilot_law.pressure_of(model.nodes.H[u], model.nodes.z[u], par))
            p2 = float(pilot_law.pressure_of(model.nodes.H[d], model.nodes.z[d], par))
            pilots.append(_pilot_model(par, model.pilots.z[k].copy(), p1, p2))
            e = stamp(u, d)
            # Y_dev ravelled row-major: (u,u), (u,d), (d,u), (d,d)
            for r, c, keep in (e[0], e[2], e[3], e[1]):
                pilot_entries.append((r, c))
                pilot_keep.append(keep)
        self._pilots = pilots

        # which groups are unknowns: not fixed, and touched by some entry
        touched = set()
        for r, c in const_entries + tank_entries:
            touched.update((r, c))
        for k in range(4):
            for (r, c), keep in zip(pipe_entries[k], keep_pipe[k], strict=True):
                if keep:
                    touched.update((r, c))
        for (r, c), keep in zip(pilot_entries, pilot_keep, strict=True):
            if keep:
                touched.update((r, c))
        unknown = sorted(gid for gid in touched if not fixed[gid])
        row_of_group = np.full(n_nodes, ISOLATED, np.int64)
        row_of_group[fixed] = FIXED
        row_of_group[unknown] = np.arange(len(unknown))
        self._row = row_of_group[group]
        self._n = len(unknown)
        if self._n == 0:
            raise ModelError(f"{net.name}: no node has an unknown head (all are fixed)")

        # value vector layout: const | pipes (4 blocks) | tanks | pilots; drop fixed entries
        all_entries = const_entries + [e for blk in pipe_entries for e in blk] + \
            tank_entries + pilot_entries
        keep_all = np.concatenate([np.ones(len(const_entries), bool), keep_pipe.ravel(),
                                   np.ones(len(tank_entries), bool),
                                   np.array(pilot_keep, bool)])
        rc = np.array(all_entries, np.int64).reshape(-1, 2)
        r = row_of_group[rc[:, 0]]
        c = row_of_group[rc[:, 1]]
        keep_all &= (r >= 0) & (c >= 0)
        positions = np.flatnonzero(keep_all)
        key = c[positions] * self._n + r[positions]  # column-major: CSC order once sorted
        unique, inverse = np.unique(key, return_inverse=True)
        self._scatter = sp.csr_matrix((np.ones(len(positions)), (inverse, positions)),
                                      shape=(len(unique), len(keep_all)))
        self._indices = (unique % self._n).astype(np.int32)
        col = unique // self._n
        self._indptr = np.searchsorted(col, np.arange(self._n + 1)).astype(np.int32)
        self._const = np.array(const_values, dtype=complex)
        self._p_len, self._p_dia, self._p_R, self._p_re = length, dia, r_lin, reynolds
        self._p_a = pipes["wave_speed"].to_numpy(dtype=float)

        # valve opening excitations
        self._valve_excitation = {}
        for j, did in enumerate(model.device_ids):
            if model.devices.type[j] != registry.VALVE or did not in net.valves.index:
                continue
            dv = model.devices
            sens = valve_law.opening_sensitivity(float(dv.kfull[j]), float(dv.k[j]),
                                                 float(dv.tau0[j]), float(dv.Q[j]))
            if sens != 0.0 and self._g[j] > 0.0:
                self._valve_excitation[did] = (int(self._row[model.devices.nu[j]]),
                                               int(self._row[model.devices.nd[j]]), sens)


def factorise(m: sp.csc_matrix):
    """SuperLU factors of Y. Y's pattern is symmetric (every stamp is), so a symmetric
    ordering of A + Aᵀ with preference for diagonal pivots (threshold 0.1, still pivoting
    where the diagonal is small) is ~25 % faster than the default on ky10."""
    return splu(m, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1,
                options={"SymmetricMode": True})


def _merge_shorts(model, g: np.ndarray) -> np.ndarray:
    """Group id of every model node: nodes joined by a short (g = inf) share one head."""
    parent = np.arange(len(model.node_ids))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for j in range(len(g)):
        if math.isinf(g[j]):
            ru, rd = find(model.devices.nu[j]), find(model.devices.nd[j])
            if ru != rd:
                parent[max(ru, rd)] = min(ru, rd)
    return np.array([find(i) for i in range(len(parent))], np.int64)


def _pilot_model(par: np.ndarray, z: np.ndarray, p1: float, p2: float) -> tuple:
    """What a pilot valve's stamp needs: its parameters, equilibrium, port pressures [Pa]
    and, when the valve library offers it, its state-space linearisation (once)."""
    linear = pilot_law.linearise(par, z, p1, p2) if hasattr(pilot_law, "linearise") else None
    return par, z, p1, p2, linear


def _pilot_stamp(pilot: tuple, s: complex) -> np.ndarray:
    """The valve's 2x2 admittance at s, ravelled row-major: on the imaginary axis through
    ``pilot_valve.nodal_admittance(par, z, p1, p2, ω)``, elsewhere from its state-space
    model (``pilot_valve.port_admittance``)."""
    par, z, p1, p2, linear = pilot
    if s.real == 0.0 or linear is None or not hasattr(pilot_law, "port_admittance"):
        y = pilot_law.nodal_admittance(par, z, p1, p2, s.imag)
    else:
        y = pilot_law.port_admittance(linear, s, float(par[pilot_law.RHO]) * G)
    return np.asarray(y, dtype=complex).ravel()


def _device_admittance(kind: str, par: np.ndarray, st: np.ndarray, head: float):
    """Y(s) of a built surge device about steady head ``head`` [m], as a shunt callable."""
    def admittance(s: complex) -> complex:
        return complex(sd_law.small_signal(s, kind, par, st, head))

    return admittance
