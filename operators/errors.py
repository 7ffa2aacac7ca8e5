"""The one error a sparse render raises for a setup it cannot render as asked."""


class SparseRenderError(ValueError):
    """The sparse render cannot run as asked; the message names the fix. The scene is unchanged."""
