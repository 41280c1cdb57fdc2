//! The file an EXR job writes into: a `File` that hands the kernel its
//! dirty pages for write-back as it goes.
//!
//! Why: on ext4 (delayed allocation and `auto_da_alloc`, its defaults), a
//! rename over an existing file first allocates and submits every block of
//! the new file not yet written back, so that a crash cannot leave it empty;
//! for a 1024² f32 EXR that is 16 MiB, in the rename, after the last band,
//! with the cores idle. Starting the write-back every few MiB moves that work
//! to while later bands render. Measured here, replacing the previous 1024²
//! f32 EXR back to back (31 alternated runs each, medians): 58 – 61 ms with
//! it against 75 ms without; to a new name it changes nothing measurable
//! (38.7 against 38.0 ms). The data's safety is unchanged: the blocks are
//! allocated and written in the usual order (no `fallocate`, whose unwritten
//! extents could read back as zeros under the final name after a crash).
//!
//! What it cannot hide is the old file's own freeing when the rename drops
//! it: about 0.7 ms per MiB on this machine's ext4 (mounted with `discard`),
//! 11 ms for a 16 MiB file, whoever writes it.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};

/// Bytes written between two starts of write-back: a few bands of a wide
/// image, large enough that the kernel gets long runs of pages.
const WRITEBACK_EVERY: u64 = 4 << 20;

/// A file whose written pages are handed to the kernel's write-back every
/// [`WRITEBACK_EVERY`] bytes (without waiting for it).
pub(super) struct WritebackFile<'a> {
    file: &'a mut File,
    /// Bytes written since write-back last started.
    pending: u64,
}

impl<'a> WritebackFile<'a> {
    pub(super) fn new(file: &'a mut File) -> Self {
        WritebackFile { file, pending: 0 }
    }

    /// Starts write-back of the whole file's dirty pages, without waiting.
    /// Only a hint: where the call does not exist or fails, the rename does
    /// the same work later, so its result is ignored.
    fn start_writeback(&mut self) {
        self.pending = 0;
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            // SAFETY: a plain system call on an open descriptor this value
            // borrows; it reads and writes no memory of ours.
            let _ = unsafe {
                libc::sync_file_range(self.file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE)
            };
        }
    }
}

impl Write for WritebackFile<'_> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let written = self.file.write(bytes)?;
        self.pending += written as u64;
        if self.pending >= WRITEBACK_EVERY {
            self.start_writeback();
        }
        Ok(written)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for WritebackFile<'_> {
    fn seek(&mut self, position: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(position)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_seeks_reach_the_file_as_they_would_directly() {
        let dir = std::env::temp_dir().join(format!("swatch-writeback-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("f");
        let mut file = File::create(&path).expect("create");
        let mut expected = Vec::new();
        {
            let mut out = WritebackFile::new(&mut file);
            // More than two write-back starts' worth, in uneven pieces.
            let piece: Vec<u8> = (0..777_777u32).map(|i| (i % 251) as u8).collect();
            for _ in 0..12 {
                out.write_all(&piece).expect("write");
                expected.extend_from_slice(&piece);
            }
            out.seek(SeekFrom::Start(5)).expect("seek");
            out.write_all(b"patched").expect("write");
            expected[5..12].copy_from_slice(b"patched");
            out.flush().expect("flush");
        }
        drop(file);
        assert_eq!(std::fs::read(&path).expect("read"), expected);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
