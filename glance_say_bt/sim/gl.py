"""Headless OpenGL for MuJoCo's renderer: pick the backend before ``mujoco`` is imported.

Why here: mujoco's Python package decides its GL backend once, at ``import mujoco``
(``mujoco/__init__.py`` imports ``mujoco.rendering.classic.gl_context``, which reads
``MUJOCO_GL`` from the environment a single time). Unset on Linux it means GLFW, which needs
a display: on a headless machine the first render fails or crashes. ``"egl"`` loads
``mujoco.egl``, which sets ``PYOPENGL_PLATFORM=egl`` (if unset) and imports PyOpenGL, whose
platform is in turn fixed at PyOpenGL's first import; ``"osmesa"`` does the same with
OSMesa. A mismatched ``PYOPENGL_PLATFORM`` makes the backend's import fail, and mujoco then
defers the error to the first ``GLContext(...)``. So the choice must be made before either
import, and a failed backend cannot be swapped for another in the same process once PyOpenGL
is loaded.

:func:`configure_gl_backend` makes that choice: a user's ``MUJOCO_GL`` is kept as it is;
otherwise EGL when an EGL device display can be initialised (probed through ``ctypes``, so
nothing is imported), else OSMesa when ``libOSMesa`` is installed, else EGL (and the first
render says what to install). ``glance_say_bt.sim`` modules that render call it at import;
call it yourself first thing if your program imports ``mujoco`` before them.

If ``mujoco`` was already imported with the GLFW default on a machine with no display and
PyOpenGL is not loaded yet, :func:`ensure_headless` still switches the renderer to the
chosen headless backend by replacing ``GLContext`` in ``mujoco.rendering.classic.gl_context``
(checked against mujoco 3.3–4.0; ``Renderer`` reads that module attribute when it is built).

System packages (Debian/Ubuntu): EGL needs ``libegl1 libgl1 libgl1-mesa-dri`` (Mesa's
``llvmpipe`` renders on the CPU when there is no GPU); OSMesa needs ``libosmesa6``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys
import warnings
from collections.abc import MutableMapping

HEADLESS_BACKENDS: tuple[str, ...] = ("egl", "osmesa")
APT_PACKAGES: dict[str, tuple[str, ...]] = {
    "egl": ("libegl1", "libgl1", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6",),
}
_EGL_PLATFORM_DEVICE_EXT = 0x313F
_EGL_VENDOR = 0x3053


class RenderingUnavailableError(RuntimeError):
    """No OpenGL context could be created; the message names what to install or set."""


def install_hint() -> str:
    egl, osmesa = " ".join(APT_PACKAGES["egl"]), " ".join(APT_PACKAGES["osmesa"])
    return (
        f"install EGL (apt-get install {egl}) and run with MUJOCO_GL=egl, or OSMesa "
        f"(apt-get install {osmesa}) and run with MUJOCO_GL=osmesa"
    )


@functools.cache
def egl_device_available() -> bool:
    """Whether an EGL device display initialises here (what ``mujoco.egl`` will need).

    Uses ``libEGL`` through ``ctypes`` so that neither mujoco nor PyOpenGL gets imported.
    """
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return False
    get_proc = lib.eglGetProcAddress
    get_proc.restype = ctypes.c_void_p
    get_proc.argtypes = [ctypes.c_char_p]
    query_addr = get_proc(b"eglQueryDevicesEXT")
    display_addr = get_proc(b"eglGetPlatformDisplayEXT")
    if not query_addr or not display_addr:
        return False
    query = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_addr)
    get_display = ctypes.CFUNCTYPE(
        ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p
    )(display_addr)
    lib.eglInitialize.restype = ctypes.c_uint
    lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.eglTerminate.argtypes = [ctypes.c_void_p]
    lib.eglQueryString.restype = ctypes.c_char_p
    lib.eglQueryString.argtypes = [ctypes.c_void_p, ctypes.c_int]
    count = ctypes.c_int(0)
    if not query(0, None, ctypes.byref(count)) or count.value < 1:
        return False
    devices = (ctypes.c_void_p * count.value)()
    if not query(count.value, devices, ctypes.byref(count)):
        return False
    for device in devices[: count.value]:
        display = get_display(_EGL_PLATFORM_DEVICE_EXT, device, None)
        if display and lib.eglQueryString(display, _EGL_VENDOR):
            # initialised already (mujoco.egl holds it: one handle per device, and
            # eglTerminate is not reference-counted, so terminating it would break mujoco)
            return True
        if display and lib.eglInitialize(display, None, None):
            lib.eglTerminate(display)
            return True
    return False


def osmesa_available() -> bool:
    return ctypes.util.find_library("OSMesa") is not None


def choose_backend(*, probe: bool = True) -> str:
    """The headless backend to use here: EGL if a device display works (``probe``; ~0.3 s
    with Mesa) or, without probing, if libEGL is installed; else OSMesa if installed; else
    EGL (so the error names EGL's packages first)."""
    egl_ok = egl_device_available() if probe else ctypes.util.find_library("EGL") is not None
    if egl_ok:
        return "egl"
    if osmesa_available():
        return "osmesa"
    return "egl"


def configure_gl_backend(
    environ: MutableMapping[str, str] | None = None, *, probe: bool = True
) -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) for headless rendering unless the user
    chose; return the backend that is, or will be, in effect.

    After ``import mujoco`` this cannot change mujoco's choice; it then returns the backend
    mujoco took (see :func:`active_backend`). ``probe=False`` skips initialising EGL to
    test it (for import-time use where rendering may never happen).
    """
    env = os.environ if environ is None else environ
    if environ is None and "mujoco" in sys.modules:
        return active_backend() or "none"
    user = env.get("MUJOCO_GL", "").strip().lower()
    if user:
        missing = {"egl": "EGL", "osmesa": "OSMesa"}.get(user)
        if missing is not None and ctypes.util.find_library(missing) is None:
            warnings.warn(
                f"MUJOCO_GL={user} but lib{missing} is not installed: mujoco's import or its "
                f"first render will fail; {install_hint()}",
                RuntimeWarning,
                stacklevel=2,
            )
        return user
    pyopengl = env.get("PYOPENGL_PLATFORM", "").strip().lower()
    backend = pyopengl if pyopengl in HEADLESS_BACKENDS else choose_backend(probe=probe)
    env["MUJOCO_GL"] = backend
    env.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def active_backend() -> str | None:
    """The backend the imported mujoco uses (``"egl"``, ``"osmesa"``, ``"glfw"``, ...), or
    ``None`` when rendering is disabled, its import failed, or mujoco is not imported."""
    mujoco = sys.modules.get("mujoco")
    if mujoco is None:
        return None
    context = getattr(mujoco, "GLContext", None)
    module = getattr(context, "__module__", "") or ""
    if module.startswith("mujoco."):
        return module.split(".")[1]
    return None


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def ensure_headless() -> str:
    """Make sure the imported mujoco renders through a usable backend; return its name.

    Imports mujoco (after :func:`configure_gl_backend`) if nobody has. When mujoco was
    imported earlier with the GLFW default, no display and no user setting, and PyOpenGL is
    not yet loaded, switches the renderer to the headless backend (see the module doc).
    """
    configure_gl_backend()
    import mujoco  # noqa: F401  (after the environment is set)

    backend = active_backend()
    user_chose = bool(os.environ.get("MUJOCO_GL", "").strip())
    if backend == "glfw" and not user_chose and not _has_display() and "OpenGL" not in sys.modules:
        backend = _switch_to(choose_backend())
    return backend or "none"


def _switch_to(backend: str) -> str:
    import importlib

    import mujoco

    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    try:
        context = importlib.import_module(f"mujoco.{backend}").GLContext
    except (ImportError, AttributeError, OSError) as exc:
        raise RenderingUnavailableError(
            f"mujoco was imported without MUJOCO_GL and the {backend!r} backend cannot be "
            f"loaded afterwards ({exc}); {install_hint()}"
        ) from exc
    gl_context = sys.modules.get("mujoco.rendering.classic.gl_context")
    if gl_context is None or not hasattr(gl_context, "GLContext"):
        raise RenderingUnavailableError(
            "mujoco was imported before a headless GL backend was chosen and this mujoco "
            "version cannot be switched afterwards: set MUJOCO_GL=egl (or osmesa) in the "
            "environment, or import glance_say_bt.sim before mujoco"
        )
    gl_context.GLContext = context
    mujoco.GLContext = context
    return backend


@functools.cache
def _probe() -> tuple[bool, str]:
    """Build a real (tiny) ``mujoco.Renderer``: creating a GL context is not enough, the
    GL functions must load too (GLFW without a display fails only there)."""
    try:
        backend = ensure_headless()
        import mujoco

        if getattr(mujoco, "GLContext", None) is None:
            return False, f"MuJoCo rendering is disabled (MUJOCO_GL={_env()!r})"
        model = mujoco.MjModel.from_xml_string("<mujoco/>")
        with mujoco.Renderer(model, height=8, width=8) as renderer:
            renderer.render()
    except Exception as exc:  # any backend failure becomes a reason, not a crash
        return False, f"MUJOCO_GL={_env()!r}: {type(exc).__name__}: {exc}"
    return True, f"MUJOCO_GL={backend}"


def _env() -> str:
    return os.environ.get("MUJOCO_GL", "")


def rendering_available() -> tuple[bool, str]:
    """``(True, backend)`` if an OpenGL context can be created here, else ``(False, why)``:
    for a test's skip reason or a CLI's warning. Cached per process."""
    return _probe()


def require_rendering() -> str:
    """The backend in use; raises :class:`RenderingUnavailableError` naming the apt
    packages when no OpenGL context can be created."""
    ok, why = rendering_available()
    if not ok:
        raise RenderingUnavailableError(
            f"cannot start headless rendering ({why}); {install_hint()}"
        )
    return why.removeprefix("MUJOCO_GL=")

