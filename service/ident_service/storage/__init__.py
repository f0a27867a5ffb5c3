"""Storage of the service: a SQL database (SQLAlchemy) and a content-addressed blob store."""

from ident_service.storage.blobs import BlobStore, StagedFile, UploadTooLarge
from ident_service.storage.db import Storage
from ident_service.storage.tables import JobLogRow, JobRow, LogRow, RobotRow

__all__ = [
    "BlobStore",
    "JobLogRow",
    "JobRow",
    "LogRow",
    "RobotRow",
    "StagedFile",
    "Storage",
    "UploadTooLarge",
]
