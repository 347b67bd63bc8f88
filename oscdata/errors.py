"""Error types. The CLI turns any :class:`OscError` into one line and a non-zero exit."""

from __future__ import annotations


class OscError(Exception):
    """A problem with the user's input or data, reported as one clear line."""


class DataError(OscError):
    """Data that violates its layout: wrong shape or dtype, NaN/inf, missing fields."""


class FormatError(OscError):
    """A file that is not what it claims to be (truncated MCAP, wrong profile, bad parquet)."""


class NotADatasetError(OscError):
    """A path that is not an oscdata dataset directory."""


class ValidationError(OscError):
    """A dataset that fails validation; ``problems`` holds one line per problem."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__(f"{len(self.problems)} problem(s): " + "; ".join(self.problems[:3]))
