"""Numba kernels that call MuJoCo's C ``mj_step`` themselves (the optional ``jit`` extra).

Some envs run a force law of their own in Python at every physics step (the cable robot's at
16 kHz), between MuJoCo steps: Python then costs more than the physics, and a thread pool cannot
overlap it (the GIL). A kernel compiled by Numba runs that loop, the law and ``mj_step`` of the env's
own model and data, in machine code and without the GIL (``nogil``), so ``PhysicsThreads`` runs the
kernels of a batch's envs on every core.

The kernels are the same arithmetic as the Python path, in the same order (Numba's default, not
``fastmath``: no reassociation, no fused multiply-add), and MuJoCo's ``mj_step`` is the C function the
bindings call; each scenario's tests hold the kernel's bits equal to its Python path. Without Numba,
with ``FO_ENVS_JIT=0`` in the environment, or where this module's checks of MuJoCo's library fail,
``ENABLED`` is False (``REASON`` says why) and the envs run their Python path.

What a kernel gets (``data_addresses``): the addresses of an env's ``MjModel`` and ``MjData`` and of
the arrays it reads and writes, and of ``mjData.ncon``. The bindings expose no address of ``ncon``:
it is the ``int`` right after ``mjData.timer`` (mjdata.h), and ``_ncon_offset`` checks that reading
on a model with and without contacts before the kernels use it."""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco
import numpy as np

try:
    import numba
    from llvmlite import binding as _llvm
    from numba import types as _types
    from numba.extending import intrinsic as _intrinsic
except ImportError:  # the jit extra is not installed
    numba = None


def _libmujoco() -> ctypes.CDLL:
    """The MuJoCo library the bindings loaded (the wheel's own file: the same handle, not a copy)."""
    here = os.path.dirname(mujoco.__file__)
    names = sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
             + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    if not names:
        raise OSError(f"no libmujoco next to the mujoco bindings in {here}")
    return ctypes.CDLL(names[0])


_CONTACT_XML = """<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
<body pos="0 0 0.5"><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"""


def _ncon_offset() -> int:
    """Byte offset of ``mjData.ncon``: after ``timer[mjNTIMER]`` (mjTimerStat: a double and an int, 16
    bytes). Checked against ``data.ncon`` with 0 and with 1 contact."""
    model = mujoco.MjModel.from_xml_string(_CONTACT_XML)
    data = mujoco.MjData(model)
    timer = data.timer.duration
    offset = timer.ctypes.data - data._address + timer.strides[0] * len(data.timer)
    for height in (0.5, 0.05):  # the sphere (radius 0.1) above the plane, then in it
        data.qpos[2] = height
        mujoco.mj_forward(model, data)
        if ctypes.c_int.from_address(data._address + offset).value != data.ncon:
            raise OSError(f"mjData.ncon is not at byte {offset} in MuJoCo {mujoco.__version__}")
    if data.ncon != 1:
        raise OSError("the ncon check's sphere did not touch its plane")
    if data.warning.number.strides[0] != 4 * WARNING_STRIDE:
        raise OSError(f"mjWarningStat is not {4 * WARNING_STRIDE} bytes in MuJoCo {mujoco.__version__}")
    return offset


#: the ints from one ``mjData.warning[i].number`` to the next (mjWarningStat: lastinfo, number)
WARNING_STRIDE = 2


REASON = ""
if numba is None:
    REASON = "numba is not installed (pip install 'fo-envs[jit]')"
elif os.environ.get("FO_ENVS_JIT", "1") == "0":
    REASON = "FO_ENVS_JIT=0"
else:
    try:
        _lib = _libmujoco()
        _NCON = _ncon_offset()
    except (OSError, AttributeError) as exc:
        REASON = f"MuJoCo's library did not pass the checks: {exc}"
ENABLED = not REASON


def data_addresses(model: mujoco.MjModel, data: mujoco.MjData) -> list[int]:
    """[model, data, qpos, qvel, qfrc_applied, ctrl, ncon, warning counts]: the addresses a kernel steps
    and reads. The warning counts (``data.warning.number``) are ints ``WARNING_STRIDE`` ints apart.
    Valid while ``data`` lives (MuJoCo allocates its arrays once)."""
    return [model._address, data._address, data.qpos.ctypes.data, data.qvel.ctypes.data,
            data.qfrc_applied.ctypes.data, data.ctrl.ctypes.data, data._address + _NCON,
            data.warning.number.ctypes.data]


if ENABLED:
    # mj_step by its address, under a name of our own: a cached kernel links to it again on load
    _llvm.add_symbol("fo_envs_mj_step", ctypes.cast(_lib.mj_step, ctypes.c_void_p).value)
    carray = numba.carray
    mj_step = _types.ExternalFunction("fo_envs_mj_step", _types.void(_types.voidptr, _types.voidptr))

    def _cast(target):
        @_intrinsic
        def cast(typingctx, address):
            sig = target(address)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(target))
            return sig, codegen
        return cast

    #: an int64 address as a pointer (``numba.carray(as_f64(a), n)`` is the n doubles there)
    as_void, as_f64, as_i32 = (_cast(_types.voidptr), _cast(_types.CPointer(_types.float64)),
                               _cast(_types.CPointer(_types.int32)))

    def njit(fn):
        """``numba.njit`` with the kernels' settings: cached on disk, without the GIL."""
        return numba.njit(fn, cache=True, nogil=True)
else:
    carray = mj_step = as_void = as_f64 = as_i32 = None

    def njit(fn):
        """Without Numba: the function itself (the envs run their Python path instead)."""
        return fn


def addresses(envs) -> np.ndarray:
    """``data_addresses`` of each env (``mj_model``, ``mj_data``) as rows of an int64 array."""
    return np.array([data_addresses(e.mj_model, e.mj_data) for e in envs], dtype=np.int64)
