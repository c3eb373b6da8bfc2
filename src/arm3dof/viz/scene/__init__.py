"""A 3-D animation of one or more runs, written to one self-contained HTML file.

:func:`write_scene_html` draws the arm of every run (a :class:`SceneTrack`: PID, SMC, STSMC,
...) side by side along y, each labelled, with the tool-point path of each run as a line and,
when a reference is given, a translucent ghost of the arm at the reference configuration. The
scene is animated with meshcat's :class:`~meshcat.animation.Animation` and exported as
meshcat's static HTML (what ``Visualizer.static_html()`` gives, made in this process from
meshcat's command objects and scene tree: none of its server's modules, ZeroMQ or IPython are
imported): the viewer's JavaScript is inlined and the scene is embedded, so
the file opens offline and makes no network request. :func:`build_scene` returns the page as a
:class:`Scene`, which shows itself in a notebook; :func:`serve_scene` serves it live with
meshcat's own server instead.

How the file is built, and why:

* The arm geometry comes from ``robot.visuals`` (:mod:`arm3dof.robots.visuals`, read from the
  URDF without opening a mesh): the URDF's primitives (box, cylinder, sphere) and mesh files
  (STL, DAE, OBJ), which are opened only here, by the one contained loader
  :func:`arm3dof.robots.meshes.load_mesh` (the real path inside the allowed directory, a
  regular file only; an OBJ's ``mtllib`` and a COLLADA file's images are never followed,
  and removed before embedding); scale and colour from the URDF — a Collada file's own
  materials are not used. Other mesh formats are skipped with a warning. A visual's pose is
  ``oMi[parent_joint] · placement`` — the ``oMg`` of ``pin.updateGeometryPlacements`` — so
  only the joints are animated and the geometries hang under them with fixed placements.
* All arms and ghosts are one three.js object tree sent with a single ``set_object``: each
  mesh file is embedded once however many arms use it, and compactly (:mod:`.compact`: the
  file's triangles as 16-bit positions, 8-bit normals and 16-bit indices, parsed from the
  contents meshcat read; a UR5's 6.7 MB of Collada text, 8.9 MB in base64, become 1.4 MB).
* The keyframes are float32 arrays (three.js reads them as such anyway), one ``position`` and
  one ``quaternion`` track per animated joint; each track keeps only the frames its
  interpolation needs (:mod:`.keyframes`, within ``precision × reach``): an arm at rest costs
  two keyframes, a fast transient keeps every frame. The clip is played by meshcat's animator.
* meshcat's static HTML replays the scene as independent asynchronous ``fetch("data:...")``
  calls, with the animation *first*. The embedded commands are decoded and replayed in order
  (objects, then the animation) by a small synchronous loader instead, so the animation always
  binds to the loaded arms and the page makes no request at all, not even to ``data:`` URLs.
  The loader also outlines the ghosts: their edges, and faintly their faces, are drawn through
  the arms, so a ghost stays visible when its arm has settled on the reference.
* A file needs no server; where one is started (:func:`serve_scene`, or if meshcat's
  modules change their layout), ``meshcat.Visualizer()`` starts a local ZeroMQ/HTTP server
  process: it is stopped in a ``finally``, also when something fails half-way. The file is
  written atomically, and the three.js ids are numbered while rendering, so the same scene
  gives the same bytes.
* The page adds an overlay (title, robot, one colour per track), its own playback controls
  at the bottom (:mod:`.controls`: play/pause, a time slider, the speed from 0.1× to 1×,
  slowed to :data:`DEFAULT_SPEED` by default so a transient can be followed) and a JSON block
  of metadata (:func:`scene_metadata`, :func:`scene_time_range`). The page's title names the
  robot. The camera is placed to fit all arms (meshcat's ``/Cameras/default/rotated/<object>``
  position); meshcat's fixed 20 m grid is replaced by a ground grid sized to the arms, under
  their lowest point, with a pedestal under each base when an arm reaches below it
  (:mod:`.ground`). In the page, meshcat's viewer is ``viewer``:
  ``viewer.animator.duration`` is the clip length, ``window.arm3dofScene.player`` drives the
  controls (``seek(t)``, ``setSpeed(x)``, ``play()``, ``pause()``) and
  ``window.arm3dofScene.ready`` turns true when loaded.

Frames are chosen from ``fps`` per second of simulated time (default 100: every sample of a
10 ms control period): frame k shows the sample nearest to ``t[0] + k/fps``, and the last
sample is always a frame, so the animation lasts exactly ``t[-1] - t[0]``. File sizes of the
thesis step (10 s): 0.90 MB with one arm, 0.92 MB with its reference ghost, 1.03 MB with
three arms and ghosts (1.87 MB keeping every frame) — 0.85 MB of viewer JavaScript; a UR5
2.4 MB and a Panda 3.1 MB with one arm and its ghost (9.9 and 15.1 MB with the Collada text
and 30 frames per second).

The modules, in the order a scene is built: ``inputs`` (:class:`SceneTrack`, validation,
:func:`frame_indices`), ``poses`` (joint poses, tool paths and layout from the Pinocchio
model), ``geometry`` (the three.js object tree: primitives, meshes, triangles, text labels),
``compact`` (meshes as compact triangles), ``keyframes`` (adaptive keyframes), ``ground``
(grid and pedestals), ``commands`` (the meshcat commands of a scene), ``server`` (the meshcat
server session and its static HTML), ``controls`` and ``page`` (the finished page and
reading it back), ``document`` (:class:`Scene`), ``build`` (the public entry points), ``live``
(:func:`serve_scene`); ``style`` holds the colours and the camera.
"""

from .build import DEFAULT_FPS, DEFAULT_PRECISION, build_scene, build_scene_html, write_scene_html
from .controls import DEFAULT_SPEED, SPEEDS
from .document import Scene
from .inputs import SceneTrack, frame_indices
from .live import LiveScene, serve_scene
from .page import find_external_references, scene_metadata, scene_time_range

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_PRECISION",
    "DEFAULT_SPEED",
    "SPEEDS",
    "LiveScene",
    "Scene",
    "SceneTrack",
    "build_scene",
    "build_scene_html",
    "find_external_references",
    "frame_indices",
    "scene_metadata",
    "scene_time_range",
    "serve_scene",
    "write_scene_html",
]
