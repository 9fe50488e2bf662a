"""The package logger (a NullHandler: applications decide where messages go)."""

import logging

logger = logging.getLogger("vdga")
logger.addHandler(logging.NullHandler())
