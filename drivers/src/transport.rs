//! Serial and TCP transports behind one interface.
