"""rosbag2-compatible MCAP bags without a ROS runtime: writer, damage-tolerant reader, recovery.

=================  ==========================================================================
module             role
=================  ==========================================================================
``definitions``    message definitions, type hashes, generated message classes
``qos``            ``offered_qos_profiles`` YAML as rosbag2 records it
``writer``         :class:`BagWriter`: rosbag2 directory, one MCAP file, metadata.yaml
``scan``           one damage-tolerant pass over an MCAP file
``reader``         :class:`BagReader`, :class:`BagMessage`, :class:`BagAttachment`
``recovery``       :func:`recover`: the readable part of a damaged bag into a complete one;
                   :func:`reindex`: the same in place for a killed recorder's bag
``stats``          recorder statistics: stamp gaps of a topic
``provenance``     package version and git revision of a recording
``cli``            ``python -m quad_mpc.bag {info,recover,reindex}``
=================  ==========================================================================

:func:`message_encoder` (CDR without rclpy, for tests and benches) comes from
:mod:`quad_mpc.cdr`.
"""

from quad_mpc.bag.definitions import (DEFINITION_SEPARATOR, message_class, message_definition,
                                      type_description_hash)
from quad_mpc.bag.errors import BagError
from quad_mpc.bag.qos import qos_profile_yaml
from quad_mpc.bag.reader import BagAttachment, BagMessage, BagReader, check_complete
from quad_mpc.bag.recovery import recover, reindex, reindex_if_unclosed, unclosed
from quad_mpc.bag.scan import MAX_CHUNK_UNCOMPRESSED, MCAP_MAGIC
from quad_mpc.bag.writer import COMPRESSIONS, METADATA_VERSION, BagWriter
from quad_mpc.bag.cli import main  # noqa: E402 - after the modules it uses
from quad_mpc.cdr import message_encoder

__all__ = [
    "BagAttachment", "BagError", "BagMessage", "BagReader", "BagWriter", "COMPRESSIONS",
    "DEFINITION_SEPARATOR", "MAX_CHUNK_UNCOMPRESSED", "MCAP_MAGIC", "METADATA_VERSION", "main",
    "check_complete",
    "message_class", "message_definition", "message_encoder", "qos_profile_yaml", "recover",
    "reindex", "reindex_if_unclosed", "type_description_hash", "unclosed",
]
