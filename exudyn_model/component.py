"""ExudynCrane: the crane model as a co-simulation Component over one persistent solver.

One `MainSolverImplicitSecondOrder` is initialised in `setup` and never restarted; each
`do_step(t, h)` advances the winches, moves the ship + crane structure to each solver step's
end pose and takes the solver steps (see `_solve_step`). A step Exudyn cannot take becomes a
StepError with Exudyn's message (design.md section 2), as do non-finite inputs and a
diverged solution.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import exudyn as exu
import numpy as np

from exudyn_model.crane import CraneHandles, build_crane
from exudyn_model.kinematics import (
    add,
    angles_and_rates,
    cross,
    lift,
    mat_t_vec,
    mat_vec,
    rxyz,
    ship_frame,
    sub,
)
from exudyn_model.params import CraneParams
from exudyn_model.ports import input_ports, output_ports
from orchestrator.component import StepError
from orchestrator.signals import ANGLES, TENSION_CMDS, TENSIONS

OV = exu.OutputVariableType

#: a tagline shorter than this fraction of the hoist length is reported as singular
_SINGULAR_TAGLINE = 0.01


class ExudynCrane:
    """The crane as a Component. Parameters for `setup`: initial swing angles `theta1_0`,
    `psi1_0` (the rope), `theta2_0`, `psi2_0` (the beam; in the ASPD the beam starts straight
    in its clamp, so these tilt the whole ASPD + beam; rad, crane frame; see build_crane),
    `taglines` (1 attached, 0 none),
    `tension_0` or `tension_0_1..4` (initial winch tensions, N) and `sea_fastened` (1: the hook is
    held rigidly to the jib, as for transport)."""

    def __init__(self, params: CraneParams, name: str = "crane") -> None:
        self.name = name
        self.params = params
        self.inputs = input_ports()
        self.outputs = output_ports()
        self._u = {k: p.start for k, p in self.inputs.items()}
        self._handles: CraneHandles | None = None
        self._tension = [0.0] * 4
        self._applied = [math.nan] * 4  # last force written to each tagline connector
        self._offset: list[float] | None = None  # gripper rest pose (cached, we own it)
        self._taglines = True
        self._out: dict[str, float] = {}
        self._d_local = [float(x) for x in params.geometry.points()["D"]]
        self._hoist_local: list[float] = [0.0, 0.0, 0.0]
        g = params.geometry
        self._base = [float(x) for x in g.base_offset]
        self._slew_cs = (math.cos(g.slew), math.sin(g.slew))
        self._struct: tuple = ()
        self._hoist_end: list[float] = [0.0, 0.0, 0.0]  # world position, last known
        self._steps = 0  # solver steps taken (for the Jacobian refresh)
        self._max_inner = params.solver.max_inner_step
        self._rope_limit = 2.0 * params.hoist.length  # spanning more: the solution diverged
        # A stale Jacobian let Newton stop early on the stiff ANCF rope (pendulum period 12 %
        # off in tests/integration): that rope rebuilds it every step.
        self._jacobian_refresh = (
            1 if params.hoist.model == "ancf" else params.solver.jacobian_refresh_steps
        )
        self._slip = 0.0  # accumulated gripper slip, rad
        self._slipping = False

    # ---- Component protocol ----------------------------------------------------------

    def setup(self, t0: float, params: Mapping[str, float]) -> None:
        known = {
            "theta1_0",
            "psi1_0",
            "theta2_0",
            "psi2_0",
            "taglines",
            "tension_0",
            "sea_fastened",
        } | {f"tension_0_{j}" for j in range(1, 5)}
        unknown = set(params) - known
        if unknown:
            raise ValueError(f"{self.name}: unknown setup parameters {sorted(unknown)}")
        angles = tuple(float(params.get(f"{a}_0", 0.0)) for a in ANGLES)
        self._taglines = bool(params.get("taglines", 1))
        common = float(params.get("tension_0", 0.0))
        self._tension = [
            float(params.get(f"tension_0_{j}", common)) if self._taglines else 0.0
            for j in range(1, 5)
        ]
        u = self._u
        roll = (u["roll"], u["roll_dot"], u["roll_ddot"])
        pitch = (u["pitch"], u["pitch_dot"], u["pitch_ddot"])
        heave = (u["heave"], u["heave_dot"], u["heave_ddot"])
        self._sc = exu.SystemContainer()
        self.mbs = self._sc.AddSystem()
        self._handles = build_crane(
            self.mbs,
            self.params,
            angles,
            roll,
            pitch,
            sea_fastened=bool(params.get("sea_fastened", 0)),
            heave=heave,
        )
        self._hoist_local = [float(x) for x in self._handles.hoist_marker_local]
        self._apply_tensions(self._tension)
        self.mbs.Assemble()
        hd = self._handles
        self._ode2_hook = self.mbs.GetNodeODE2Index(hd.hook_node)
        self._ode2_beam = -1 if hd.beam_node is None else self.mbs.GetNodeODE2Index(hd.beam_node)
        ref = self.mbs.GetNodeParameter(hd.hook_node, "referenceCoordinates")
        point = self.params.suspension == "hook"  # a NodePoint: position = reference + q
        self._hook_ref = [float(x) for x in ref[:3]] if point else [0.0, 0.0, 0.0]
        self._ss = self._settings()
        self._solver = exu.MainSolverImplicitSecondOrder()
        self._ss.timeIntegration.startTime = t0
        self._ss.timeIntegration.endTime = t0 + self.params.solver.max_inner_step
        self._ss.timeIntegration.numberOfSteps = 1
        # InitializeSolver computes the initial accelerations from the model as it stands:
        # the rope's damper must see the jib head's velocity (rotation and heave) by then, or
        # it pulls with d v_D . e at t0 (design.md, "initial accelerations").
        sd = self.mbs.systemData
        q, qt = sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist()
        self._hoist_end = self._hoist_end_state(q, qt)[0]
        self._place_structure(0.0)
        self._solver.InitializeSolver(self.mbs, self._ss)
        self._update_outputs()

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Allowed before setup: the ship motion given then is the pose the crane is built in."""
        for key, value in values.items():
            if key not in self._u:
                raise KeyError(f"{self.name} has no input '{key}'")
            self._u[key] = float(value)

    def do_step(self, t: float, h: float) -> None:
        hd = self._handles
        if hd is None:
            raise StepError(self.name, t, "do_step before setup")
        if not all(map(math.isfinite, self._u.values())):
            key = next(k for k, v in self._u.items() if not math.isfinite(v))
            raise StepError(self.name, t, f"input '{key}' is {self._u[key]}")
        before = self._tension
        self._advance_winches(h)
        self._apply_tensions([0.5 * (a + b) for a, b in zip(before, self._tension, strict=True)])
        n = max(1, math.ceil(h / self._max_inner - 1e-9))
        hi = h / n
        for i in range(n):  # one solver step each: the structure moves to each step's end
            self._place_structure((i + 1) * hi)
            self._solve_step(t + i * hi, t + (i + 1) * hi, t)
        if hd.gripper is not None:
            self._gripper_slip()
        self._update_outputs()
        length = self._out["hoist_length"]
        if not (math.isfinite(length) and length < self._rope_limit):
            raise StepError(
                self.name,
                t,
                f"solution diverged: the {self.params.hoist.length} m "
                f"hoist rope now spans {length:.6g} m",
            )

    @property
    def handles(self) -> CraneHandles | None:
        """The built model's Exudyn indices (None before setup and after terminate), for
        read-only views of its state (exudyn_model.geometry); nothing here changes the plant."""
        return self._handles

    @property
    def structure_pose(self) -> tuple[list[float], list[list[float]]]:
        """O2 (world, m) and the crane attitude (crane -> world) the structure was last moved
        to: the pose the solver used at the last step's end (after setup: at t0)."""
        return self._struct[0], self._struct[1]

    def get_outputs(self) -> dict[str, float]:
        if self._handles is None:
            raise StepError(self.name, math.nan, "get_outputs before setup")
        return dict(self._out)

    def set_parameter(self, name: str, value: float) -> None:
        """The crane has no tunable parameters (its values are fixed when it is built)."""
        raise KeyError(f"{self.name} has no tunable parameter {name!r}")

    def input_buffers(self) -> dict[str, tuple[dict, str]]:
        """Each input as (store, key): the master writes connected values straight in."""
        if self._handles is None:
            raise StepError(self.name, math.nan, "input_buffers before setup")
        return {name: (self._u, name) for name in self.inputs}

    def output_buffers(self) -> dict[str, tuple[dict, str]]:
        """Each output as (store, key), current after every do_step."""
        if self._handles is None:
            raise StepError(self.name, math.nan, "output_buffers before setup")
        return {name: (self._out, name) for name in self.outputs}

    def terminate(self) -> None:
        if self._handles is not None:
            self._solver.FinalizeSolver(self.mbs, self._ss)
            self._handles = None

    # ---- internals ----------------------------------------------------------------------

    def _settings(self) -> exu.SimulationSettings:
        s = self.params.solver
        ss = exu.SimulationSettings()
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = 1e30
        ss.solution.file.writeInitialValues = False
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.newton.useModifiedNewton = True
        ss.timeIntegration.newton.relativeTolerance = s.newton_relative_tolerance
        ss.timeIntegration.newton.absoluteTolerance = self._newton_absolute_tolerance()
        ss.timeIntegration.generalizedAlpha.spectralRadius = s.spectral_radius
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
        if self.params.hoist.model == "ancf":
            # With the ANCF rope (pinned at both ends by spherical joints) the first step failed
            # at random ("Newton has been stopped" at t = 0) in some processes and not in others:
            # up to 37 of 40 fresh models in one process, none in the next, same inputs; the
            # spring rope never. Skipping the initial-acceleration solve or using Exudyn's own
            # dense solver each made it go away in our stress runs (0 of 120); we could not pin
            # the cause down, so the ANCF rope takes both. Cost: the generalized-alpha start
            # takes zero initial accelerations (a 2 deg pendulum's 0.34 m/s2; the ANCF period
            # test is unaffected) and a slower linear solve for an option used off the hot path.
            ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
            ss.timeIntegration.generalizedAlpha.computeInitialAccelerations = False
        ss.show.statistics = False
        ss.show.computationTime = False
        return ss

    def _newton_absolute_tolerance(self) -> float:
        """Newton's absolute tolerance on the force residual (N): the relative tolerance times
        the weight the hoist rope carries.

        Exudyn stops Newton when the residual fell by relativeTolerance from the step's
        initial residual OR is below absoluteTolerance (default 1e-10 N). A plant at rest
        starts each step almost in equilibrium: the initial residual is M a (rig hook at
        theta1 -0.005 deg: 0.007 N), so the relative goal (7e-11 N) is below round-off and only
        the absolute one can stop Newton. But the stiff rope's force moves in steps of
        EA/L x ulp(|position|) (rig 9e-11 N, full scale 1.8e-7 N): Newton stalled at 1.3e-10 N,
        SolveSteps halved the step down to its minimum and the plant failed ("reduction of
        step size reached minimum step size"; the rig hook with a regular payload at 16.24 s,
        and 16 of 16 hook plants started at rest, rig and full scale, within 17 s). Relative
        to the weight (a 1e-8 imbalance of the largest force: rig 1.6e-6 N, full scale 8e-4 N)
        the goal does not depend on how fast the plant moves and lies far above that
        round-off (17000x rig, 4400x full scale)."""
        p = self.params
        return max(1e-10, p.solver.newton_relative_tolerance * p.hanging_mass * p.gravity)

    def _solve_step(self, t0: float, t1: float, t_comm: float) -> None:
        """One implicit step from t0 to t1.

        Exudyn's SolveSteps rebuilds the Newton Jacobian on every call. Driving the step
        through the solver's own InitializeStep / DiscontinuousIteration / FinishStep keeps
        the modified-Newton Jacobian for SolverSettings.jacobian_refresh_steps steps (15 %
        faster, results equal to 1e-8 m). A step that fails this way is retried from the
        saved state with SolveSteps, which can reduce its step size; only if that fails too
        does the step fail."""
        sol, mbs, ss = self._solver, self.mbs, self._ss
        it = sol.it
        it.startTime, it.endTime, it.currentStepSize = t0, t1, t1 - t0
        if self._steps % self._jacobian_refresh == 0:
            sol.conv.jacobianUpdateRequested = True
        self._steps += 1
        saved = mbs.systemData.GetSystemState()
        sol.InitializeStep(mbs, ss)
        if sol.DiscontinuousIteration(mbs, ss):
            sol.FinishStep(mbs, ss)
            return
        residual = sol.conv.residual  # where Newton stopped on the full step
        mbs.systemData.SetSystemState(saved)
        it.startTime, it.endTime = t0, t1
        if not sol.SolveSteps(mbs, ss):
            raise StepError(self.name, t_comm, self._failure_message(residual))

    def _failure_message(self, residual: float) -> str:
        """Exudyn's error and where Newton stopped on the full step against its goals; and, if
        a tagline has (almost) no length, that it is singular: at its anchor a tagline's pull
        has no direction."""
        sol, newton = self._solver, self._ss.timeIntegration.newton
        msg = (
            f"Exudyn: {sol.GetErrorString().strip()} (Newton stopped at a residual of"
            f" {residual:.3g} N on the full step; goal {newton.absoluteTolerance:.3g} N or"
            f" {newton.relativeTolerance:g} of the step's initial residual)"
        )
        lengths = [float(self.mbs.GetObjectOutput(o, OV.Distance)) for o in self._handles.taglines]
        j = min(range(4), key=lambda i: lengths[i])
        if self._taglines and lengths[j] < _SINGULAR_TAGLINE * self.params.hoist.length:
            msg += (
                f"; singular tagline geometry: tagline {j + 1} (to {'FSNK'[j]}) is"
                f" {lengths[j]:.3g} m long: its attachment sits at its anchor, where the pull"
                " has no direction"
            )
        return msg

    def _place_structure(self, dt: float) -> None:
        """Move the ship + crane structure to its pose `dt` after the step's start (the
        ship inputs are that start's roll, pitch, heave, rates, accelerations) and give the
        hoist rope the jib head's velocity along the rope (ground markers carry none).
        Heave translates the structure along the inertial vertical (O1 = [0, 0, heave])."""
        u = self._u
        r = u["roll"] + u["roll_dot"] * dt + 0.5 * u["roll_ddot"] * dt * dt
        p = u["pitch"] + u["pitch_dot"] * dt + 0.5 * u["pitch_ddot"] * dt * dt
        rd = u["roll_dot"] + u["roll_ddot"] * dt
        pd = u["pitch_dot"] + u["pitch_ddot"] * dt
        z = u["heave"] + u["heave_dot"] * dt + 0.5 * u["heave_ddot"] * dt * dt
        zd = u["heave_dot"] + u["heave_ddot"] * dt
        ship, att, omega = ship_frame(r, p, rd, pd, self._slew_cs)
        o2 = lift(mat_vec(ship, self._base), z)
        self._struct = (o2, att, omega, z, zd)
        mbs, hd = self.mbs, self._handles
        mbs.SetObjectParameter(hd.structure, "referencePosition", o2)
        mbs.SetObjectParameter(hd.structure, "referenceRotation", att)
        if hd.hoist_is_spring:
            d = add(o2, mat_vec(att, self._d_local))
            end = self._hoist_end
            e = sub(end, d)
            norm = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            v_d = lift(cross(omega, lift(d, -z)), zd)  # rotation about O1, and its heave
            offset = (v_d[0] * e[0] + v_d[1] * e[1] + v_d[2] * e[2]) / norm
            mbs.SetObjectParameter(hd.hoist, "velocityOffset", offset)

    def _gripper_slip(self) -> None:
        """Cap the clamp's torque at the slip torque (a Jenkins friction element, explicit
        between steps): where k |phi - phi0| exceeds it, the clamp's rest pose phi0 slides."""
        g = self.params.gripper
        o = self._handles.gripper
        rot = self.mbs.GetObjectOutput(o, OV.Rotation).tolist()
        if self._offset is None:
            self._offset = [float(x) for x in self.mbs.GetObjectParameter(o, "offset")]
        off = self._offset
        elastic = [rot[i] - off[3 + i] for i in range(3)]
        size = math.sqrt(sum(e * e for e in elastic))
        slipping = g.stiffness * size > g.slip_torque
        if slipping:
            keep = g.slip_torque / (g.stiffness * size)
            for i in range(3):
                new = rot[i] - elastic[i] * keep
                self._slip += abs(new - off[3 + i])
                off[3 + i] = new
            self.mbs.SetObjectParameter(o, "offset", off)
        if slipping != self._slipping:
            # A sliding clamp transmits only its friction torque: no viscous part while it slips.
            damping = np.zeros((6, 6))
            if not slipping:
                damping[3, 3] = damping[4, 4] = damping[5, 5] = g.damping
            self.mbs.SetObjectParameter(o, "damping", damping.tolist())
            self._slipping = slipping

    def _advance_winches(self, h: float) -> None:
        """First-order lag toward the command, rate-limited; a winch never pushes."""
        if not self._taglines:
            self._tension = [0.0] * 4
            return
        w = self.params.winch
        gain = 1.0 - math.exp(-h / w.time_constant)
        limit = w.rate_limit * h
        u = self._u
        new = []
        for j, tension in enumerate(self._tension):
            cmd = max(0.0, u[TENSION_CMDS[j]])
            step = min(limit, max(-limit, (cmd - tension) * gain))
            new.append(max(0.0, tension + step))
        self._tension = new

    def _apply_tensions(self, tensions: list[float]) -> None:
        """Write tagline forces, skipping connectors whose force did not change."""
        for j, (o, value) in enumerate(zip(self._handles.taglines, tensions, strict=True)):
            if value != self._applied[j]:
                self.mbs.SetObjectParameter(o, "force", value)
                self._applied[j] = value

    def _hoist_end_state(self, q: list[float], qt: list[float]) -> tuple[list[float], list[float]]:
        """World position and velocity of the hoist rope's lower end, from the ODE2
        coordinates `q` and their rates `qt` (the hook's node; the ASPD's pin above its CoM)."""
        i = self._ode2_hook
        hp = add(self._hook_ref, q[i : i + 3])
        hv = qt[i : i + 3]
        if self.params.suspension == "aspd":
            a_h, w_h = rxyz(q[i + 3 : i + 6], qt[i + 3 : i + 6])
            arm = mat_vec(a_h, self._hoist_local)
            hp, hv = add(hp, arm), add(hv, cross(w_h, arm))
        return hp, hv

    def _update_outputs(self) -> None:
        # Plain-float arithmetic: numpy's per-call overhead on 3-vectors dominated the step.
        hd, mbs = self._handles, self.mbs
        # All coordinates in two calls (instead of ~7 GetNodeOutput calls); the bodies'
        # positions, rotations and angular velocities follow from them in plain floats.
        q = mbs.systemData.GetODE2Coordinates().tolist()
        qt = mbs.systemData.GetODE2Coordinates_t().tolist()
        # crane frame: O2, attitude (crane -> world), omega; the heave and its rate
        pos, att, omega, z, zd = self._struct
        d = add(pos, mat_vec(att, self._d_local))

        def crane_frame(x: list[float], v: list[float]) -> tuple[list[float], list[float]]:
            """Position relative to D and its rate of change as seen in the crane frame
            (the frame rotates about O1 = [0, 0, heave] and heaves with it: a crane-fixed
            point moves at omega x (x - O1) + heave_dot)."""
            rel_w = sub(x, d)
            v_rel = sub(lift(v, -zd), cross(omega, lift(x, -z)))
            return mat_t_vec(att, rel_w), mat_t_vec(att, v_rel)

        hp, hv = self._hoist_end_state(q, qt)
        self._hoist_end = hp
        rel1, rel1_dot = crane_frame(hp, hv)
        out = self._out
        out["theta1"], out["psi1"], out["theta1_dot"], out["psi1_dot"] = angles_and_rates(
            rel1, rel1_dot
        )
        out["hoist_length"] = math.sqrt(rel1[0] ** 2 + rel1[1] ** 2 + rel1[2] ** 2)
        out["hook_x"], out["hook_y"], out["hook_z"] = mat_t_vec(att, sub(hp, pos))
        if hd.beam_node is not None:
            i = self._ode2_beam
            bp = q[i : i + 3]  # Rxyz nodes have zero reference coordinates
            b_att, b_w = rxyz(q[i + 3 : i + 6], qt[i + 3 : i + 6])
            axis_w = [-b_att[0][2], -b_att[1][2], -b_att[2][2]]  # local -z: top -> CoM
            axis_c = mat_t_vec(att, axis_w)
            axis_c_dot = mat_t_vec(att, sub(cross(b_w, axis_w), cross(omega, axis_w)))
            (out["theta2"], out["psi2"], out["theta2_dot"], out["psi2_dot"]) = angles_and_rates(
                axis_c, axis_c_dot
            )
            out["beam_x"], out["beam_y"], out["beam_z"] = mat_t_vec(att, sub(bp, pos))
        else:
            for a in ("theta2", "psi2", "theta2_dot", "psi2_dot"):
                out[a] = 0.0
            out["beam_x"], out["beam_y"], out["beam_z"] = (
                out["hook_x"],
                out["hook_y"],
                out["hook_z"],
            )
        for j in range(4):
            out[TENSIONS[j]] = self._tension[j]
        out["gripper_slip"] = self._slip
