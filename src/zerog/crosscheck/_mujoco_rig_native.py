"""The MuJoCo rig twin's control callback as native code: a numba ``cfunc`` MuJoCo calls itself.

:func:`zerog.crosscheck.mujoco_rig.run_rig` evaluates the joint controller, the servo laws and the hard hold
of the beam cables at every RK4 stage (four a step). Through ``mujoco.set_mjcb_control`` each stage is a
Python call (the bindings' trampoline, the callback's own Python, a dozen MuJoCo calls from Python, three
numba dispatches): about 60 µs against MuJoCo's 5 µs of the stage's own work. Here the callback is one
compiled function installed as MuJoCo's ``mjcb_control`` pointer: it reads MuJoCo's state through the
pointers of ``mjData``, calls MuJoCo's functions (``mj_fwdActuation``, ``mj_fwdAcceleration``,
``mj_solveM``, ``mj_jacSite``, ``mj_jacDot``) directly, and runs the very kernels of
:mod:`zerog.crosscheck._mujoco_rig_kernels` on the same numbers in the same order, so its run is the
Python callback's (tests/test_mujoco_rig_fast.py, tests/test_mujoco_rig_figures.py).

How the compiled callback finds its run's data: one context block (int64 words: addresses, sizes, flags;
:class:`Context`), whose address the process keeps in one C variable (``zerog_mujoco_rig_ctx``, made here and
registered with LLVM before the callback is compiled or loaded from numba's cache, so the cached machine code
refers to it by name). The arrays MuJoCo allocates once per ``mjData`` (qpos, qvel, ctrl, qfrc_applied,
site_xpos, tendon lengths and velocities, qacc_smooth) are passed by address; the constraint arrays, which
MuJoCo lays out anew at every stage, and the time are read from the ``mjData`` struct at their offsets, found
here by matching the struct's words against the bindings' own arrays (:func:`struct_offsets`; the run falls
back to the Python callback when they cannot be found).

Where it applies (:func:`applies`): MuJoCo's shared library found, dense constraint Jacobian, at most two
beam cables (the closed-form hard solve; more take ``numpy.linalg.solve`` in the Python callback), and the
stage times on the half-step grid of the segment (always, in run_rig; a stage off it stops the run, which is
then repeated with the Python callback).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import llvmlite.binding as llb
import numpy as np
from llvmlite import ir
from numba import carray, cfunc, types
from numba.extending import intrinsic

from ..errors import CrosscheckError
from ._mujoco_rig_kernels import control_step, hold_solve, row_bias

__all__ = ["AVAILABLE", "Context", "applies", "install", "struct_offsets"]

_CTX_SYMBOL = "zerog_mujoco_rig_ctx"


def _library() -> str | None:
    import mujoco

    here = os.path.dirname(mujoco.__file__)
    for pat in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        hits = sorted(glob.glob(os.path.join(here, pat)))
        if hits:
            return hits[0]
    return None


_LIB_PATH = _library()
#: The context cell: a C int64 holding the address of the current run's context block.
_CELL = ctypes.c_int64(0)
AVAILABLE = _LIB_PATH is not None and os.path.exists("/proc/self/mem")
if AVAILABLE:
    llb.load_library_permanently(_LIB_PATH)  # MuJoCo's functions resolve by name in the compiled callback
    llb.add_symbol(_CTX_SYMBOL, ctypes.addressof(_CELL))
    _LIB = ctypes.CDLL(_LIB_PATH)  # the bindings' own copy (same file: the same handle and globals)
    _MJCB_CONTROL = ctypes.c_void_p.in_dll(_LIB, "mjcb_control")


@intrinsic
def _ctx_address(typingctx):
    def codegen(context, builder, sig, args):
        mod = builder.module
        gv = mod.globals.get(_CTX_SYMBOL)
        if gv is None:
            gv = ir.GlobalVariable(mod, ir.IntType(64), _CTX_SYMBOL)
            gv.linkage = "external"
        return builder.load(gv)
    return types.int64(), codegen


def _pointer_intrinsic(numba_type, llvm_type):
    @intrinsic
    def cast(typingctx, addr):
        def codegen(context, builder, sig, args):
            return builder.inttoptr(args[0], llvm_type.as_pointer())
        return numba_type(types.int64), codegen
    return cast


_pf64 = _pointer_intrinsic(types.CPointer(types.float64), ir.DoubleType())
_pi64 = _pointer_intrinsic(types.CPointer(types.int64), ir.IntType(64))
_pi32 = _pointer_intrinsic(types.CPointer(types.int32), ir.IntType(32))
_pu8 = _pointer_intrinsic(types.CPointer(types.uint8), ir.IntType(8))
_pi8 = _pointer_intrinsic(types.CPointer(types.int8), ir.IntType(8))
_vp = _pointer_intrinsic(types.voidptr, ir.IntType(8))


@intrinsic
def _addr(typingctx, ptr):
    def codegen(context, builder, sig, args):
        return builder.ptrtoint(args[0], ir.IntType(64))
    return types.int64(types.voidptr), codegen


_V, _I = types.voidptr, types.int32
_fwdActuation = types.ExternalFunction("mj_fwdActuation", types.void(_V, _V))
_fwdAcceleration = types.ExternalFunction("mj_fwdAcceleration", types.void(_V, _V))
_solveM = types.ExternalFunction("mj_solveM", types.void(_V, _V, _V, _V, _I))
_jacSite = types.ExternalFunction("mj_jacSite", types.void(_V, _V, _V, _V, _I))
_jacDot = types.ExternalFunction("mj_jacDot", types.void(_V, _V, _V, _V, _V, _I))

# context block: int64 words (addresses of float64 (f), int64 (i), int32, uint8 or int8 arrays; sizes; flags)
_FIELDS = (
    "cf",  # float64 scalars, _F_* below
    "n", "m", "nb", "nv", "nq", "nu", "nsite", "ntendon", "G", "nconst",
    "off_time", "off_efc_type", "off_efc_id", "off_efc_J", "off_efc_R", "off_efc_aref",  # offsets in mjData
    "qpos", "qvel", "ctrl", "qfrc_applied", "site_xpos", "ten_length", "ten_velocity", "qacc_smooth",  # f
    "arm_qpos", "arm_dof", "kp", "kd", "Q", "QD", "V", "TAU", "dh", "trig", "rev", "base", "mass", "com",
    "inertia", "vmass", "vpoint", "lift", "lpoint", "no_ext", "coulomb", "held_r", "point_sites", "pivot",
    "servo_par", "servo_qpos", "servo_dof", "limited", "servo_act", "servo_inertia", "r_cmd",
    "ref_q", "ref_qd", "ref_qdd", "const_act", "const_tension",
    "pt_sites", "car_sites", "pt_bodies", "car_bodies", "jac", "b_tendons", "b_len0", "ddpoly", "eq_ids",
    "rows", "bias", "J", "X", "tau_out",
    "modified", "has_coulomb", "sampled", "hold", "curved", "eq_type",
)
_C = {name: k for k, name in enumerate(_FIELDS)}
_NC = len(_FIELDS)
_F = {name: k for k, name in enumerate(("gacc", "eps_c", "psi_offset", "tau_v", "held_psi", "t0", "half",
                                        "psi_cmd", "status"))}
_NF = len(_F)

# the indices as module constants (numba freezes globals into the compiled code)
(C_CF, C_N, C_M, C_NB, C_NV, C_NQ, C_NU, C_NSITE, C_NTEN, C_G, C_NCONST, C_OFF_TIME, C_OFF_TYPE, C_OFF_ID,
 C_OFF_J, C_OFF_R, C_OFF_AREF, C_QPOS, C_QVEL, C_CTRL, C_QFRC, C_SXPOS, C_TLEN, C_TVEL, C_QACCS, C_ARM_QPOS,
 C_ARM_DOF, C_KP, C_KD, C_Q, C_QD, C_VV, C_TAU, C_DH, C_TRIG, C_REV, C_BASE, C_MASS, C_COM, C_INERTIA, C_VMASS,
 C_VPOINT, C_LIFT, C_LPOINT, C_NOEXT, C_COULOMB, C_HELD_R, C_PSITES, C_PIVOT, C_SPAR, C_SQPOS, C_SDOF, C_LIMITED,
 C_SACT, C_SINERT, C_RCMD, C_REFQ, C_REFQD, C_REFQDD, C_CACT, C_CTEN, C_PT, C_CAR, C_PTB, C_CARB, C_JAC, C_BT,
 C_BLEN0, C_DDPOLY, C_EQIDS, C_ROWS, C_BIAS, C_J, C_X, C_TAUOUT, C_MOD, C_HASC, C_SAMPLED, C_HOLD, C_CURVED,
 C_EQTYPE) = range(_NC)
F_GACC, F_EPS, F_PSIOFF, F_TAUV, F_HELDPSI, F_T0, F_HALF, F_PSICMD, F_STATUS = range(_NF)

#: status codes the callback leaves in the context (0: ran)
STATUS_OFF_GRID, STATUS_ROWS = 1.0, 2.0


def _load_i64(addr):
    return carray(_pi64(addr), (1,))[0]


if AVAILABLE:
    from numba import njit

    _load_i64 = njit(_load_i64, cache=True)

    @cfunc(types.void(types.voidptr, types.voidptr), cache=True)
    def control(m, d):
        """MuJoCo's mjcb_control for run_rig: run_rig's control_fast, every step of it compiled."""
        ci = carray(_pi64(_ctx_address()), (_NC,))
        cf = carray(_pf64(ci[C_CF]), (_NF,))
        n, mc, nb, nv, G = ci[C_N], ci[C_M], ci[C_NB], ci[C_NV], ci[C_G]
        dd = _addr(d)
        qfrc = carray(_pf64(ci[C_QFRC]), (nv,))
        tt = carray(_pf64(dd + ci[C_OFF_TIME]), (1,))[0]
        x = (tt - cf[F_T0]) / cf[F_HALF]
        j = int(np.rint(x))  # round half to even, as Python's round
        if not (abs(x - j) < 1e-6 and 0 <= j < G):
            cf[F_STATUS] = STATUS_OFF_GRID
            for k in range(nv):
                qfrc[k] = math.nan
            return
        rq = carray(_pf64(ci[C_REFQ]), (G, n))
        rqd = carray(_pf64(ci[C_REFQD]), (G, n))
        rqdd = carray(_pf64(ci[C_REFQDD]), (G, n))
        qpos = carray(_pf64(ci[C_QPOS]), (ci[C_NQ],))
        qvel = carray(_pf64(ci[C_QVEL]), (nv,))
        ctrl = carray(_pf64(ci[C_CTRL]), (ci[C_NU],))
        sxpos = carray(_pf64(ci[C_SXPOS]), (ci[C_NSITE], 3))
        TAU = carray(_pf64(ci[C_TAU]), (1, n))
        r_cmd = carray(_pf64(ci[C_RCMD]), (mc,))
        psi_cmd = control_step(
            qpos, qvel, carray(_pi64(ci[C_ARM_QPOS]), (n,)), carray(_pi64(ci[C_ARM_DOF]), (n,)), rq[j], rqd[j],
            rqdd[j], carray(_pf64(ci[C_KP]), (n,)), carray(_pf64(ci[C_KD]), (n,)), carray(_pf64(ci[C_Q]), (1, n)),
            carray(_pf64(ci[C_QD]), (1, n)), carray(_pf64(ci[C_VV]), (1, n)), TAU,
            carray(_pf64(ci[C_DH]), (n, 4)), carray(_pf64(ci[C_TRIG]), (n, 2)), carray(_pi8(ci[C_REV]), (n,)),
            ci[C_MOD] != 0, carray(_pf64(ci[C_BASE]), (4, 4)), carray(_pf64(ci[C_MASS]), (n,)),
            carray(_pf64(ci[C_COM]), (n, 3)), carray(_pf64(ci[C_INERTIA]), (n, 3, 3)),
            carray(_pf64(ci[C_VMASS]), (n,)), carray(_pf64(ci[C_VPOINT]), (n, 3)), carray(_pf64(ci[C_LIFT]), (n,)),
            carray(_pf64(ci[C_LPOINT]), (n, 3)), cf[F_GACC], carray(_pf64(ci[C_NOEXT]), (1, n, 3)),
            carray(_pf64(ci[C_COULOMB]), (n,)), ci[C_HASC] != 0, cf[F_EPS], ci[C_SAMPLED] != 0, cf[F_HELDPSI],
            carray(_pf64(ci[C_HELD_R]), (mc,)), sxpos, carray(_pi64(ci[C_PSITES]), (mc,)),
            carray(_pf64(ci[C_PIVOT]), (2,)), cf[F_PSIOFF], carray(_pf64(ci[C_SPAR]), (1 + mc, 4)),
            carray(_pi64(ci[C_SQPOS]), (1 + mc,)), carray(_pi64(ci[C_SDOF]), (1 + mc,)),
            carray(_pu8(ci[C_LIMITED]), (1 + mc,)), carray(_pi64(ci[C_SACT]), (1 + mc,)),
            carray(_pf64(ci[C_SINERT]), (1 + mc,)), cf[F_TAUV], ctrl, qfrc, r_cmd)
        nconst = ci[C_NCONST]
        if nconst > 0:
            cact = carray(_pi64(ci[C_CACT]), (nconst,))
            cten = carray(_pf64(ci[C_CTEN]), (nconst,))
            for k in range(nconst):
                ctrl[cact[k]] = cten[k]
        if ci[C_HOLD] != 0:
            # the beam cables' rows come first in MuJoCo's constraint list (equalities first)
            etype = carray(_pi32(_load_i64(dd + ci[C_OFF_TYPE])), (nb,))
            eid = carray(_pi32(_load_i64(dd + ci[C_OFF_ID])), (nb,))
            eq_ids = carray(_pi64(ci[C_EQIDS]), (nb,))
            for k in range(nb):
                if eid[k] != eq_ids[k] or etype[k] != ci[C_EQTYPE]:
                    cf[F_STATUS] = STATUS_ROWS
                    for i in range(nv):
                        qfrc[i] = math.nan
                    return
            _fwdActuation(m, d)
            _fwdAcceleration(m, d)
            efc_J = carray(_pf64(_load_i64(dd + ci[C_OFF_J])), (nb * nv,))
            J = carray(_pf64(ci[C_J]), (nb, nv))
            X = carray(_pf64(ci[C_X]), (nb, nv))
            for r in range(nb):
                for k in range(nv):
                    J[r, k] = efc_J[r * nv + k]
            _solveM(m, d, _vp(ci[C_X]), _vp(ci[C_J]), nb)
            # the rows' J̇·q̇ (run_rig's row_bias_fast): site Jacobians and their rates, then the kernel
            pt = carray(_pi64(ci[C_PT]), (nb,))
            car = carray(_pi64(ci[C_CAR]), (nb,))
            ptb = carray(_pi64(ci[C_PTB]), (nb,))
            carb = carray(_pi64(ci[C_CARB]), (nb,))
            jac0 = ci[C_JAC]
            blk = 3 * nv * 8  # bytes of one (3, nv) block
            null = _vp(0)
            for b in range(nb):
                base_ = jac0 + 4 * b * blk
                _jacSite(m, d, _vp(base_), null, pt[b])
                _jacDot(m, d, _vp(base_ + blk), null, _vp(ci[C_SXPOS] + 24 * pt[b]), ptb[b])
                _jacSite(m, d, _vp(base_ + 2 * blk), null, car[b])
                _jacDot(m, d, _vp(base_ + 3 * blk), null, _vp(ci[C_SXPOS] + 24 * car[b]), carb[b])
            bias = carray(_pf64(ci[C_BIAS]), (nb,))
            ntend = ci[C_NTEN]
            row_bias(carray(_pf64(jac0), (4 * nb, 3, nv)), qvel, sxpos, pt, car, ci[C_CURVED] != 0,
                     carray(_pf64(ci[C_DDPOLY]), (nb, 3)), carray(_pf64(ci[C_TLEN]), (ntend,)),
                     carray(_pf64(ci[C_TVEL]), (ntend,)), carray(_pi64(ci[C_BT]), (nb,)),
                     carray(_pf64(ci[C_BLEN0]), (nb,)), bias)
            hold_solve(J, X, carray(_pf64(_load_i64(dd + ci[C_OFF_AREF])), (nb,)), carray(_pi64(ci[C_ROWS]), (nb,)),
                       bias, carray(_pf64(ci[C_QACCS]), (nv,)), carray(_pf64(_load_i64(dd + ci[C_OFF_R])), (nb,)))
        out = carray(_pf64(ci[C_TAUOUT]), (n,))
        for k in range(n):
            out[k] = TAU[0, k]
        cf[F_PSICMD] = psi_cmd


def _read(address: int, size: int) -> bytes:
    """``size`` bytes of this process's memory at ``address`` (through /proc/self/mem: an unmapped page ends the
    read instead of the process)."""
    with open("/proc/self/mem", "rb", buffering=0) as f:
        f.seek(address)
        return f.read(size)


_SCALARS = {"mjtSize": 8, "size_t": 8, "uintptr_t": 8, "int64_t": 8, "uint64_t": 8, "int": 4, "unsigned int": 4,
            "mjtNum": 8, "double": 8, "float": 4, "mjtBool": 1, "mjtByte": 1, "char": 1, "unsigned char": 1}


def _layout(t, memo: dict):
    """(size, alignment) in bytes of a type of MuJoCo's introspected headers (x86-64 / AArch64 C layout)."""
    from mujoco.introspect import ast_nodes, enums, structs

    if isinstance(t, ast_nodes.PointerType):
        return 8, 8
    if isinstance(t, ast_nodes.ArrayType):
        size, align = _layout(t.inner_type, memo)
        return size * int(np.prod(t.extents)), align
    if isinstance(t, ast_nodes.ValueType):
        if t.name in _SCALARS:
            return _SCALARS[t.name], _SCALARS[t.name]
        if t.name in enums.ENUMS:
            return 4, 4
        if t.name in structs.STRUCTS:
            offsets, size, align = _struct_layout(t.name, memo)
            return size, align
    raise CrosscheckError(f"no C layout known for MuJoCo's type {t!r}; expected a scalar, enum, struct, array or "
                          "pointer of mujoco.introspect")


def _struct_layout(name: str, memo: dict):
    """(field -> byte offset, size, alignment) of struct ``name`` from MuJoCo's own header description."""
    from mujoco.introspect import structs

    if name in memo:
        return memo[name]
    offsets, pos, align = {}, 0, 1
    for f in structs.STRUCTS[name].fields:
        size, a = _layout(f.type, memo)
        pos = (pos + a - 1) // a * a
        offsets[f.name] = pos
        pos += size
        align = max(align, a)
    memo[name] = (offsets, (pos + align - 1) // align * align, align)
    return memo[name]


def struct_offsets(d) -> dict | None:
    """Byte offsets in ``d``'s ``mjData`` struct of ``time`` and of the constraint arrays' pointers (efc_type,
    efc_id, efc_J, efc_R, efc_aref), or None where they cannot be trusted.

    The offsets come from MuJoCo's own description of its headers (``mujoco.introspect``, C layout rules), and
    each is then checked against the struct in memory: the pointer words must hold the bindings' own arrays'
    addresses, and the time word a value written there for the check (also the pointers of qpos, qvel and
    qacc_smooth, which bracket the struct). Without constraint rows (nefc = 0) the efc pointers are not
    checked (a run without beam cables does not read them)."""
    try:
        offsets, size, _ = _struct_layout("mjData", {})
    except (CrosscheckError, KeyError, ImportError):
        return None
    pointers = ["qpos", "qvel", "qacc_smooth"] + (["efc_type", "efc_id", "efc_J", "efc_R", "efc_aref"]
                                                   if d.nefc > 0 else [])
    if any(k not in offsets for k in pointers + ["time"]):
        return None
    t_keep = d.time
    probe = 7.3e5 + math.pi
    d.time = probe
    try:
        raw = _read(int(d._address), size)
    except OSError:
        return None
    finally:
        d.time = t_keep
    if len(raw) != size:
        return None
    word = lambda off: int.from_bytes(raw[off:off + 8], "little")  # noqa: E731
    if np.frombuffer(raw[offsets["time"]:offsets["time"] + 8], dtype=np.float64)[0] != probe:
        return None
    if any(word(offsets[k]) != int(getattr(d, k).ctypes.data) for k in pointers):
        return None
    return {k: offsets[k] for k in ("time", "efc_type", "efc_id", "efc_J", "efc_R", "efc_aref")}


def applies(model, d, nb: int) -> bool:
    """Whether the compiled callback can run this model: MuJoCo's library found, a dense constraint Jacobian,
    at most two beam cables."""
    import mujoco

    return AVAILABLE and nb <= 2 and not mujoco.mj_isSparse(model) and d.nefc >= nb


class Context:
    """The context block of one run and the arrays it points to (kept alive here)."""

    def __init__(self, **arrays):
        self.keep = {}
        self.ci = np.zeros(_NC, dtype=np.int64)
        self.cf = np.zeros(_NF)
        self.ci[C_CF] = self.cf.ctypes.data
        for name, v in arrays.items():
            self[name] = v

    def __setitem__(self, name, v):
        k = _C[name]
        if isinstance(v, np.ndarray):
            if not v.flags.c_contiguous:
                v = np.ascontiguousarray(v)
            self.keep[name] = v
            self.ci[k] = v.ctypes.data if v.size else 0
        else:
            self.ci[k] = int(v)

    def array(self, name):
        return self.keep[name]

    def set_f(self, name, value: float):
        self.cf[_F[name]] = value

    def get_f(self, name) -> float:
        return float(self.cf[_F[name]])

    def set_grid(self, t0: float, half: float, start: int, size: int, ref):
        """The reference grid of the next steps: rows start … start + size − 1 of ``ref`` (q, q̇, q̈, each
        (N, n) float64; kept here while the context lives), at times t0 + k·half."""
        refs = self.keep.setdefault("refs", {})
        key = id(ref)
        if key not in refs:
            arrays = [np.ascontiguousarray(a, dtype=float) for a in ref]
            refs[key] = (ref, arrays, [a.ctypes.data for a in arrays])
        ci, row = self.ci, 8 * int(self.ci[C_N])
        aq, aqd, aqdd = refs[key][2]
        ci[C_REFQ] = aq + start * row
        ci[C_REFQD] = aqd + start * row
        ci[C_REFQDD] = aqdd + start * row
        ci[C_G] = size
        self.cf[F_T0], self.cf[F_HALF] = t0, half


class install:
    """``with install(ctx):`` MuJoCo calls the compiled callback with ``ctx`` at every stage (mjcb_control),
    and nothing after."""

    def __init__(self, ctx: Context):
        self.ctx = ctx

    def __enter__(self):
        import mujoco

        mujoco.set_mjcb_control(None)
        _CELL.value = int(self.ctx.ci.ctypes.data)
        _MJCB_CONTROL.value = control.address
        return self.ctx

    def __exit__(self, *exc):
        import mujoco

        _MJCB_CONTROL.value = None
        mujoco.set_mjcb_control(None)
        _CELL.value = 0
        return False
