"""The local database of known people and their face crops (SQLite, one transaction a change)."""

from facedb.names import FaceDBError, validate_name
from facedb.store import FaceDB, PersonInfo

__all__ = ["FaceDB", "FaceDBError", "PersonInfo", "validate_name"]
