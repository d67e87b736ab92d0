"""rosbag2 bags of the graph: write (crash-safe MCAP + metadata.yaml), read, recover, info."""
from .info import bag_info, format_bag_info
from .reader import BagMessage, BagReader, bag_files, read_messages
from .recover import RecoverReport, recover, recover_bag
from .series import load_series
from .writer import BagWriter, WriterOptions

__all__ = [
    "BagMessage", "BagReader", "BagWriter", "RecoverReport", "WriterOptions", "bag_files", "bag_info",
    "format_bag_info", "load_series", "read_messages", "recover", "recover_bag",
]
