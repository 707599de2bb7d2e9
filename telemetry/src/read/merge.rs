//! Several logs read as one stream, merged by log time.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use super::{LogMessage, LogReader, MessageView, ReadError};

/// Several logs (one per vehicle, or the parts of a run) merged by log time: a k-way merge over
/// each log's current message. Ties go to the log given first.
pub struct MergedReader<R> {
    readers: Vec<LogReader<R>>,
    heap: BinaryHeap<Reverse<(u64, usize)>>,
    /// The log whose message was given last: it moves on at the next call.
    given: Option<usize>,
}

impl MergedReader<BufReader<File>> {
    /// Open every path (all must be circum logs).
    pub fn open<P: AsRef<Path>>(paths: &[P]) -> Result<Self, ReadError> {
        let readers = paths
            .iter()
            .map(LogReader::open)
            .collect::<Result<Vec<_>, _>>()?;
        MergedReader::new(readers)
    }
}

impl<R: Read> MergedReader<R> {
    pub fn new(readers: Vec<LogReader<R>>) -> Result<Self, ReadError> {
        let mut merged = MergedReader {
            readers,
            heap: BinaryHeap::new(),
            given: None,
        };
        for i in 0..merged.readers.len() {
            merged.refill(i)?;
        }
        Ok(merged)
    }

    fn refill(&mut self, i: usize) -> Result<(), ReadError> {
        if self.readers[i].advance()? {
            if let Some(m) = self.readers[i].current() {
                self.heap.push(Reverse((m.log_time, i)));
            }
        }
        Ok(())
    }

    /// The next message of all logs by log time, with the index of the log it came from.
    pub fn next_message(&mut self) -> Result<Option<(usize, LogMessage)>, ReadError> {
        Ok(self.next_view()?.map(|(i, m)| (i, m.to_message())))
    }

    /// The next message of all logs by log time, borrowed from its log's reader (no copy),
    /// with the index of the log it came from.
    pub fn next_view(&mut self) -> Result<Option<(usize, MessageView<'_>)>, ReadError> {
        if let Some(i) = self.given.take() {
            self.refill(i)?;
        }
        let Some(Reverse((_, i))) = self.heap.pop() else {
            return Ok(None);
        };
        self.given = Some(i);
        Ok(self.readers[i].current().map(|m| (i, m)))
    }

    /// The logs, in the order given (for their info and reports).
    pub fn readers(&self) -> &[LogReader<R>] {
        &self.readers
    }

    /// Bytes read from all logs.
    pub fn bytes_read(&self) -> u64 {
        self.readers.iter().map(|r| r.bytes_read()).sum()
    }
}

impl<R: Read> Iterator for MergedReader<R> {
    type Item = Result<(usize, LogMessage), ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_message().transpose()
    }
}
