//! The streaming pipeline and its supervisor. Nothing is implemented yet: issue #6 brings the
//! stage processes, the iceoryx2 service contract and `vo-daemon run`.
