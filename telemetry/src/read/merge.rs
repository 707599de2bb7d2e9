//! Several logs read as one stream, merged by log time.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use super::{LogMessage, LogReader, ReadError};

/// Several logs (one per vehicle, or the parts of a run) merged by log time: a k-way merge
/// holding one message per log. Ties go to the log given first.
pub struct MergedReader<R> {
    readers: Vec<LogReader<R>>,
    heads: Vec<Option<LogMessage>>,
    heap: BinaryHeap<Reverse<(u64, usize)>>,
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
            heads: (0..readers.len()).map(|_| None).collect(),
            readers,
            heap: BinaryHeap::new(),
        };
        for i in 0..merged.readers.len() {
            merged.refill(i)?;
        }
        Ok(merged)
    }

    fn refill(&mut self, i: usize) -> Result<(), ReadError> {
        if let Some(m) = self.readers[i].next_message()? {
            self.heap.push(Reverse((m.log_time, i)));
            self.heads[i] = Some(m);
        }
        Ok(())
    }

    /// The next message of all logs by log time, with the index of the log it came from.
    pub fn next_message(&mut self) -> Result<Option<(usize, LogMessage)>, ReadError> {
        let Some(Reverse((_, i))) = self.heap.pop() else {
            return Ok(None);
        };
        let m = self.heads[i].take();
        self.refill(i)?;
        Ok(m.map(|m| (i, m)))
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
