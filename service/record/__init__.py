"""Recordings and live views of the bus: MCAP files (``cableplug record``, ``[record]``), their
replay (``cableplug replay``) and Foxglove's WebSocket viewer (``[viewer]``).

Every message is kept as it travelled (a channel per key, encoding ``cableplug-msgpack``), and
the topics a person looks at are also converted to Foxglove's well-known schemas (images, the
cable cloud, the model and its frames, joints, alignment errors) so a file opens in Foxglove as
it is. See ``recorder.Recorder`` (the pipeline) and ``views`` (the conversions).
"""
