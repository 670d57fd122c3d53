"""The tbem version, in one place (imported by every module that records it in an output)."""

__version__ = "0.2.15"
