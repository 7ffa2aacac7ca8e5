"""Scene settings of compressive rendering: ``scene.cvr``.

No ``from __future__ import annotations`` in the modules that declare
properties: Blender reads the annotations as objects.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import solvers
from ..operators.advice import ADAPTIVE_SHARE
from ..operators.render.sparse import GUIDE_SAMPLES

DISTRIBUTION_ITEMS = [
    ("lps", "Low Discrepancy", "Anderson's linear pixel shuffle: evenly spread and progressive"),
    ("random", "Random", "Uniformly random pixels (seeded)"),
    ("poisson", "Poisson Disk", "Blue-noise pixels, no two close together"),
    ("grid", "Grid", "Regular lattices: m pixels of every k x k block (fraction m/k^2: 1/4, 1/2, 3/4, 1/9, ...)"),
]
METHOD_ITEMS = [
    ("auto", "Automatic", "Spline, Triharmonic, Spline + TV or TV, whichever best predicts rendered pixels held "
     "out of the frame's own recovery; the slower methods are tried only when the faster ones fall short"),
    ("ss", "Spline (SS)", "Variational spline: best on smooth images such as volumes, and the fastest"),
    ("triharmonic", "Triharmonic", "Third-order smooth interpolation through every sample: best on noise-free "
     "(converged) samples of smooth shading; keeps the noise of noisy ones"),
    ("hybrid", "Spline + TV", "The spline where the image is smooth, a total-variation fill at edges: suits "
     "surfaces and path-traced light; slower than the spline"),
    ("tv", "Total Variation (TV)", "Keeps hard edges, but staircases smooth gradients; the slowest of the "
     "automatic choices"),
    ("cs-wavelet", "CS-Wavelet", "Compressive sensing baseline (blurred wavelets)"),
    ("cs-gradient", "CS-Gradient", "Compressive sensing baseline (gradient domain)"),
]
DENOISE_ITEMS = [
    ("auto", "Automatic", "On for Cycles scenes whose pixels make a lattice: on volumes it reaches a denoised full "
     "render's quality in less time, on surfaces it is the better compressive route. The panel says why"),
    ("on", "On", "Render lattices (grid: 1/4, 1/2, 3/4, 1/9, ... of the pixels), denoise each at its resolution, then recover"),
    ("off", "Off", "Recover the samples as rendered"),
]
TEMPORAL_ITEMS = [
    ("auto", "Automatic", "Animations of volume scenes: move the rendered pixels with the frame and recover each "
     "frame with the frames on each side of it (surfaces: each frame alone)"),
    ("off", "Off", "Recover every frame of an animation alone"),
]
GUIDE_ITEMS = [
    ("auto", "Automatic", "Decided for each frame from its denoised samples: on where a guided recovery predicts "
     "held-out samples better (texture), off where the shading does not follow the albedo (gloss); off for volumes"),
    ("on", "On", "Also render a full-resolution albedo guide (no diffuse bounce) and recover the colour guided by it"),
    ("off", "Off", "No guide"),
]
BACKEND_ITEMS = [
    ("auto", "Automatic", "Grid for lattices, else the sparse camera where it can reproduce the scene camera, "
     "else a full render"),
    ("camera", "Sparse Camera", "Trace only the chosen pixels through an OSL camera (CPU, OptiX)"),
    ("grid", "Low-Resolution Grid", "A low-resolution render of a lattice; every device"),
    ("mask", "Full Render", "Render the whole frame and keep the chosen pixels (no time saved)"),
]


class CompressiveSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(
        name="Compressive Rendering", default=True,
        description="Show and use the compressive render settings of this scene")
    fraction: FloatProperty(
        name="Pixels", default=0.25, min=0.01, max=1.0, subtype="FACTOR",
        description="Fraction of the frame's pixels that are rendered")
    distribution: EnumProperty(name="Distribution", items=DISTRIBUTION_ITEMS, default="lps")
    seed: IntProperty(name="Seed", default=0, min=0, description="Random/Poisson seed, LPS ordering offset")
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="auto")
    auto_smoothing: BoolProperty(
        name="Automatic Smoothing", default=True,
        description="SS: choose the spline weight from the rendered pixels' Monte-Carlo noise (cross-validation) "
        "and keep isolated bright samples (fireflies) from spreading; off: the weight below")
    smoothing: FloatProperty(
        name="Smoothing", default=1e-2, min=1e-6, max=10.0, soft_max=1.0, precision=4,
        description="SS: weight of the spline energy (more: smoother, less faithful to the rendered pixels)")
    tolerance: FloatProperty(
        name="Noise Tolerance", default=0.0, min=0.0, max=1.0, precision=4,
        description="TV, CS: allowed RMS deviation from each rendered value (0: keep them exactly)")
    perceptual: BoolProperty(
        name="Perceptual Domain", default=True,
        description="Recover colour passes in display-like values (errors weighted as they are seen); off: in "
        "scene-linear values")
    backend: EnumProperty(name="Back-end", items=BACKEND_ITEMS, default="auto")
    denoise: EnumProperty(
        name="Denoise Samples", items=DENOISE_ITEMS, default="auto",
        description="Denoise the rendered samples on a lattice (OpenImageDenoise at its resolution) before "
        "recovering the frame")
    guides: EnumProperty(
        name="Albedo Guide", items=GUIDE_ITEMS, default="auto",
        description="With denoised samples: render the surfaces' albedo at every pixel and recover the colour as "
        "that albedo times the recovered shading; brings back surface texture")
    guide_samples: IntProperty(
        name="Guide Samples", default=GUIDE_SAMPLES, min=1, max=4096,
        description="Samples per pixel of the albedo guide (no diffuse bounce; an aliased guide costs detail)")
    adaptive: FloatProperty(
        name="Adaptive Share", default=ADAPTIVE_SHARE, min=0.0, max=0.9, subtype="FACTOR",
        description="Share of the pixels placed by a second render where the first recovery is least certain "
        "(0: a single render); helps most on surfaces with sharp edges")
    upscale: IntProperty(
        name="Upscale", default=1, min=1, max=8,
        description="Output at this many times the scene's resolution")
    temporal: EnumProperty(
        name="Across Frames", items=TEMPORAL_ITEMS, default="auto",
        description="Animations: recover each frame with its neighbours' samples, warped onto it by their motion "
        "(colour its own samples do not support is left out)")
    keep_sparse: BoolProperty(
        name="Keep Sparse Pixels", default=False,
        description="Write the rendered pixels beside each animation frame (name.sparse.exr, what `cvr recover` "
        "reads); a still always keeps them as its Sparse image")
    compare: BoolProperty(
        name="Compare with Full Render", default=False,
        description="Also render the full frame (costs a full render) to show the error image of the recovery")
    output: StringProperty(
        name="Output", default="", subtype="FILE_PATH",
        description="Animation frames: # becomes the frame number; .exr keeps every pass. Empty: the "
        "preferences' output folder")

    @property
    def smooths_automatically(self) -> bool:
        """The method chooses its spline weight from the samples unless given one (SS)."""
        return self.takes_smoothing and solvers.method_options(self.method)["lam"] == "auto"

    @property
    def takes_smoothing(self) -> bool:
        """The method's main parameter is the spline weight (the others take a noise tolerance)."""
        return "lam" in solvers.method_options(self.method)

    @property
    def takes_tolerance(self) -> bool:
        """The method may deviate from the rendered values by a noise tolerance (exact interpolators may not)."""
        return "eps" in solvers.method_options(self.method)

    def denoise_choice(self) -> tuple[bool, str]:
        """(denoise the samples?, why) for this scene and these settings."""
        from ..operators.advice import choose_denoise

        distribution = None if self.distribution in ("lps", "grid") else self.distribution
        return choose_denoise(self.id_data, self.denoise, fraction=self.fraction, backend=self.backend,
                              scale=self.upscale, distribution=distribution)

    def guides_choice(self) -> tuple[bool, str]:
        """(render an albedo guide?, why) for this scene and these settings."""
        from ..operators.advice import choose_guides

        denoise = self.upscale == 1 and self.denoise_choice()[0]
        if self.guides == "on" and not denoise:
            return False, "the guide upsamples denoised lattices: set Denoise Samples on"
        return choose_guides(self.id_data, self.guides, denoise=denoise)

    def temporal_choice(self) -> tuple[int, str]:
        """(frames on each side, why) for an animation of the scene's frame range."""
        from ..operators.temporal import choose_temporal

        scene = self.id_data
        return choose_temporal(self.temporal, range(scene.frame_start, scene.frame_end + 1, max(1, scene.frame_step)),
                               scene)

    def method_options(self) -> dict:
        if self.smooths_automatically and self.auto_smoothing:
            options = {}
        elif self.takes_smoothing:
            options = {"lam": self.smoothing}
        elif self.takes_tolerance:
            options = {"eps": self.tolerance}
        else:
            options = {}
        if not self.perceptual:
            options["perceptual"] = False
        return options


def register():
    bpy.types.Scene.cvr = bpy.props.PointerProperty(type=CompressiveSettings)


def unregister():
    del bpy.types.Scene.cvr
