//! The two clocks of an HTTP/1 connection that hyper keeps as one: the time a
//! client has to send a request's headers (`--header-timeout-ms`) and the
//! time a kept-alive connection may sit between requests (`--idle-timeout-ms`).
//!
//! hyper's header read timeout starts when the connection starts waiting
//! for a request, so it also closes idle kept-alive connections, at the
//! header timeout: a client that pauses 11 s between previews would pay a
//! new connection each time, and raising the header timeout to the idle one
//! would let half-sent headers hold a socket for a minute. So the socket is
//! wrapped here and the clocks kept apart by what crosses it:
//!
//! - a new connection, and one whose first byte of a request has arrived,
//!   must complete the headers (an empty line, CRLF CRLF or LF LF) within
//!   the header timeout;
//! - once they are complete nothing here times out: the body has the
//!   request's own time limit (408) and the render the same (503);
//! - once the server has written (its answer), the connection is idle and
//!   must start its next request within the idle timeout; each write
//!   restarts it, so a long answer that is still flowing is never idle;
//! - an answer the client stops reading (no byte goes out for the idle
//!   timeout) is given up: hyper does not read while its writes wait, so
//!   without this a stalled reader would hold its socket and its file (and
//!   the file's memory reservation) for as long as it liked.
//!
//! A timer that runs out fails the read or write with `TimedOut` and hyper
//! closes the connection. HTTP/2 (its preface opens the connection) has only
//! the idle timer: its streams are not a request's headers, and a connection
//! with no byte either way for the idle timeout is closed.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

/// Where a connection is in its request cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Waiting for the next request after an answer (the idle timer runs).
    Idle,
    /// In a request's headers (the header timer runs); `newlines` is how far
    /// the empty line that ends them has been matched (see [`Phase::after`]).
    Headers { newlines: u8 },
    /// Headers complete: the body and the handler (no timer here).
    Request,
    /// HTTP/2: its streams are not a request's headers, so only the idle
    /// timer runs, restarted by every byte either way.
    Http2,
}

impl Phase {
    /// The phase after reading `bytes` in this one: the headers end at a line
    /// feed, an optional carriage return, and a line feed.
    fn after(self, bytes: &[u8]) -> Phase {
        let Phase::Headers { mut newlines } = self else {
            return self;
        };
        for &b in bytes {
            newlines = match (newlines, b) {
                (_, b'\n') if newlines > 0 => return Phase::Request,
                (_, b'\n') => 1,
                (1, b'\r') => 2,
                _ => 0,
            };
        }
        Phase::Headers { newlines }
    }
}

/// The start of HTTP/2's connection preface.
const H2_PREFACE: &[u8] = b"PRI * HTTP/2.0";

/// A socket with the header and idle timers (see the module docs).
pub struct Timed<S> {
    inner: S,
    header: Duration,
    idle: Duration,
    phase: Phase,
    /// Whether nothing has been read yet (the preface check).
    fresh: bool,
    deadline: Pin<Box<Sleep>>,
}

impl<S> Timed<S> {
    /// `inner` with `header` to send each request's headers and `idle`
    /// between requests; the first request's headers are timed from now.
    pub fn new(inner: S, header: Duration, idle: Duration) -> Timed<S> {
        Timed {
            inner,
            header,
            idle,
            phase: Phase::Headers { newlines: 0 },
            fresh: true,
            deadline: Box::pin(tokio::time::sleep(header)),
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for Timed<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = &mut *self;
        let before = buf.filled().len();
        match Pin::new(&mut this.inner).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                let read = &buf.filled()[before..];
                if read.is_empty() {
                    return Poll::Ready(Ok(())); // end of stream
                }
                if std::mem::take(&mut this.fresh) && read.starts_with(H2_PREFACE) {
                    this.phase = Phase::Http2;
                }
                if this.phase == Phase::Http2 {
                    let at = Instant::now() + this.idle;
                    this.deadline.as_mut().reset(at);
                }
                if this.phase == Phase::Idle {
                    // A request's first byte: its headers are timed from here.
                    this.phase = Phase::Headers { newlines: 0 };
                    let at = Instant::now() + this.header;
                    this.deadline.as_mut().reset(at);
                }
                this.phase = this.phase.after(read);
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => {
                let timed = !matches!(this.phase, Phase::Request);
                if timed && this.deadline.as_mut().poll(cx).is_ready() {
                    let what = match this.phase {
                        Phase::Headers { .. } => "request header timeout",
                        _ => "idle timeout",
                    };
                    return Poll::Ready(Err(io::Error::new(io::ErrorKind::TimedOut, what)));
                }
                Poll::Pending
            }
        }
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for Timed<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        let written = Pin::new(&mut this.inner).poll_write(cx, data);
        this.after_write(written, cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        let written = Pin::new(&mut this.inner).poll_write_vectored(cx, data);
        this.after_write(written, cx)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// The error of an answer no byte of which went out for the idle timeout.
fn stalled() -> io::Error {
    io::Error::new(io::ErrorKind::TimedOut, "answer not read: idle timeout")
}

impl<S> Timed<S> {
    /// A write's outcome, seen by the timers: progress restarts the idle
    /// timer, a wait past it ends the answer.
    fn after_write(
        &mut self,
        written: Poll<io::Result<usize>>,
        cx: &mut Context<'_>,
    ) -> Poll<io::Result<usize>> {
        match written {
            Poll::Ready(Ok(n)) => self.wrote(n, cx),
            Poll::Pending if self.stalled(cx) => return Poll::Ready(Err(stalled())),
            _ => {}
        }
        written
    }

    /// Whether a write that cannot proceed has waited out the idle timer
    /// (which the last write started); registers the wake-up otherwise.
    fn stalled(&mut self, cx: &mut Context<'_>) -> bool {
        matches!(self.phase, Phase::Idle | Phase::Http2)
            && self.deadline.as_mut().poll(cx).is_ready()
    }

    /// The server wrote `n` bytes: an answer (or its part) went out, so the
    /// connection is idle from now until the next request's first byte.
    ///
    /// The timer is polled here, with the writing task's context, so that it
    /// wakes the connection when it runs out: hyper, whose read is already
    /// waiting on the socket, does not read again after an answer until the
    /// socket or a timer wakes it, and a timer never polled wakes nobody.
    fn wrote(&mut self, n: usize, cx: &mut Context<'_>) {
        if n > 0 {
            if self.phase != Phase::Http2 {
                self.phase = Phase::Idle;
            }
            let at = Instant::now() + self.idle;
            self.deadline.as_mut().reset(at);
            let _ = self.deadline.as_mut().poll(cx);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_end_at_an_empty_line_however_it_is_split() {
        let start = Phase::Headers { newlines: 0 };
        assert_eq!(
            start.after(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n"),
            Phase::Request
        );
        assert_eq!(start.after(b"GET / HTTP/1.1\nHost: x\n\n"), Phase::Request);
        // One byte at a time, as a trickling client sends them.
        let mut phase = start;
        for b in b"GET / HTTP/1.1\r\nHost: x\r\n\r" {
            phase = phase.after(&[*b]);
            assert_ne!(phase, Phase::Request);
        }
        assert_eq!(phase.after(b"\n"), Phase::Request);
        // A line break inside a line is not the end; nor is CR CR LF.
        assert_eq!(
            start.after(b"GET / HTTP/1.1\r\nHost: x\r\r\n"),
            Phase::Headers { newlines: 1 }
        );
        // Other phases do not look at the bytes.
        assert_eq!(Phase::Idle.after(b"\n\n"), Phase::Idle);
        assert_eq!(Phase::Request.after(b"x"), Phase::Request);
    }
}
