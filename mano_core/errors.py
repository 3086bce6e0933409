"""Exceptions and warnings of mano_core."""


class ModelFormatError(ValueError):
    """A model file or a model field is malformed, unsafe or not a MANO hand model."""


class SideWarning(UserWarning):
    """The side of a model disagrees with its file name, metadata or geometry."""


class ConventionWarning(UserWarning):
    """Parameters do not look like what their convention claims (units, PCA, rotations, ranges)."""
