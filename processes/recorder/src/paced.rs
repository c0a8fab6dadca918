//! A file writer held to a byte rate: `handclay record --write-limit MB/s` bounds the disk
//! bandwidth a recording takes, and stands in for a slow disk (what happens when the disk
//! cannot keep up: the queue fills and samples are dropped and counted, the rig goes on).

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::time::{Duration, Instant};

pub struct PacedFile {
    inner: BufWriter<File>,
    /// Bytes per second; None: as fast as the disk goes.
    limit: Option<f64>,
    start: Instant,
    written: u64,
}

impl PacedFile {
    pub fn new(file: File, limit_mb_s: Option<f64>) -> Self {
        PacedFile {
            inner: BufWriter::new(file),
            limit: limit_mb_s.map(|m| m * 1e6),
            start: Instant::now(),
            written: 0,
        }
    }
}

impl Write for PacedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        if let Some(rate) = self.limit {
            // Sleep until the bytes so far fit the rate: a disk that takes this long.
            let due = Duration::from_secs_f64(self.written as f64 / rate);
            if let Some(wait) = due.checked_sub(self.start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for PacedFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_are_held_to_the_limit_and_arrive_whole() {
        let path = std::env::temp_dir().join(format!("paced-{}.bin", std::process::id()));
        let mut w = PacedFile::new(File::create(&path).unwrap(), Some(1.0));
        let t = Instant::now();
        for _ in 0..10 {
            w.write_all(&[7u8; 20_000]).unwrap();
        }
        w.flush().unwrap();
        // 200 kB at 1 MB/s: at least 0.2 s.
        assert!(
            t.elapsed() >= Duration::from_millis(195),
            "{:?}",
            t.elapsed()
        );
        assert_eq!(std::fs::read(&path).unwrap(), vec![7u8; 200_000]);
        std::fs::remove_file(&path).unwrap();
    }
}
