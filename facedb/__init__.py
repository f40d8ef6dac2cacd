"""The local database of known people and their face crops (SQLite, one transaction a change)."""

from facedb.store import FaceDB, FaceDBError, PersonInfo, validate_name

__all__ = ["FaceDB", "FaceDBError", "PersonInfo", "validate_name"]
