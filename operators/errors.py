"""Every error the sparse-rendering floor raises.

A :class:`SparseRenderError` (and its subclasses) means the setup cannot be
rendered as asked; its message names the fix and the user's scene is unchanged.
The two cancellations are not failures: the user stopped the work.
"""


class SparseRenderError(ValueError):
    """The sparse render cannot run as asked; the message names the fix. The scene is unchanged."""


class UnsupportedCamera(SparseRenderError):
    """The scene camera cannot be reproduced by the sparse camera."""


class GridUnavailable(SparseRenderError):
    """The frame cannot be rendered as a low-resolution lattice."""


class BackgroundRenderError(SparseRenderError):
    """The background Blender failed; the message is one line naming the kept log."""


class RenderCancelled(RuntimeError):
    """Blender's render was cancelled (Esc, or the render job was stopped)."""


class RecoveryCancelled(Exception):
    """The job was cancelled before the recovery finished."""
