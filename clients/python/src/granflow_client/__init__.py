"""A typed Python client of the granflow service (``granflow serve``).

    from granflow_client import Client
    gf = Client("http://127.0.0.1:8080", token="...")
    job = gf.submit(spec)
    for event in job.stream(): ...
    job.frame("stress")          # a pandas DataFrame
"""

from .client import FINISHED, FRAMES, Client, Job, ResultFile, Summary, Sweep
from .errors import FieldError, GranflowError
from .events import Done, Event, Positions, Profile, Progress, Q6, Status, Stress, Unknown

__all__ = [
    "Client", "Job", "Sweep", "Summary", "ResultFile", "FINISHED", "FRAMES",
    "GranflowError", "FieldError",
    "Event", "Progress", "Stress", "Q6", "Profile", "Positions", "Status", "Done", "Unknown",
]
