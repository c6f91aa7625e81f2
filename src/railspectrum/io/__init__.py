"""Files: atomic writes, staged output and the table writers (the bottom layer).

Nothing here imports the rest of railspectrum; every other layer may import this one.
"""

from railspectrum.io.files import StagedOutput, atomic_path
from railspectrum.io.tables import format_number, json_text, spectrum_csv_text, write_parquet_stream

__all__ = [
    "StagedOutput",
    "atomic_path",
    "format_number",
    "json_text",
    "spectrum_csv_text",
    "write_parquet_stream",
]
