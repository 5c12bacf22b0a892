"""Protocol access for the host: the MAVLink 2 dialect and the CAN database of shared/protocol/.

``definitions``  file locations, canonical form and protocol hash, the error-code table
``records``      the 40-byte trajectory record and the CRCs of the upload session
``mavlink``      encode/decode of every dialect message with pymavlink (dialect generated on use)
``can``          encode/decode of every CAN frame with cantools, node id in the identifier
``limits``       value ranges of every field, read from the DBC
``identity``     the protocol-hash check of MEC_IDENTITY
``upload``       the host's side of the trajectory upload session (HostUpload)
``canbus``       the robot on any python-can bus, configured the python-can way (CanLink)
``canclient``    the robot on CAN behind MavClient's interface (CanClient), for the HIL scenarios
``bench``        upload time and wire efficiency against the MAVLink mission protocol
"""

from .errors import DecodeError, DefinitionError, EncodeError, LinkError, ProtocolMismatchError

__all__ = ["LinkError", "EncodeError", "DecodeError", "ProtocolMismatchError", "DefinitionError"]
