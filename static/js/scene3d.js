// The 3D playback (viser's bundled client in a same-origin iframe) tied to the page's time
// cursor. viser's playback bar is a React (Mantine) form: a number box for the time (s, shown
// with one decimal), a slider (its hidden <input> holds the exact time) and a play button.
// Seeking = typing into the number box (what a user does; viser then pauses and jumps);
// reading = the slider's hidden input, polled. Nothing of viser is changed or copied.
// Recording time tau (s) = motion time t − t of the first sample (app/viz/recording.py).

const POLL_MS = 50;

export class SceneLink {
  // frame: the <iframe>; t0: s, time of the first sample; onTime(t): the scene's own
  // playback or scrubber moved to motion time t (s); onKey(event): a keydown inside the
  // scene (viser's client takes the focus when it starts; the page's keys work there too).
  constructor(frame, t0, onTime, onKey = null) {
    this.onKey = onKey;
    this.frame = frame;
    this.t0 = t0;
    this.onTime = onTime;
    this.wanted = null; // last time we asked for (s, motion time), sent once viser is up
    this.sent = null; // tau (s) we last typed
    this.pending = 0; // performance.now() (ms) until which the slider may still show older times
    this.seen = null; // tau (s) last read
    this.linked = false;
    this.timer = setInterval(() => this.poll(), POLL_MS);
  }

  doc() {
    try { return this.frame.contentDocument; } catch { return null; }
  }

  parts() {
    const d = this.doc();
    if (!d) return null;
    const box = d.querySelector("input.mantine-NumberInput-input");
    const slider = d.querySelector(".mantine-Slider-root input[type=hidden]");
    return box && slider ? { d, box, slider } : null;
  }

  // Move the scene to motion time t (s); it pauses there (viser's own behaviour on a seek).
  seek(t) {
    this.wanted = t;
    const p = this.parts();
    if (!p) return false;
    const tau = Math.max(0, t - this.t0);
    if (this.sent !== null && Math.abs(tau - this.sent) < 1e-7) return true;
    // one seek at a time: the next once viser has shown this one (a hover sweep would
    // otherwise queue a scene rebuild per mouse move and starve the page's frames)
    if (this.pending && performance.now() < this.pending) return true;
    const win = p.d.defaultView;
    const set = Object.getOwnPropertyDescriptor(win.HTMLInputElement.prototype, "value").set;
    // the box's caret handling focuses it on every change, which would pull the keyboard
    // focus (and the page's scroll) into the scene: no focus for the length of our typing
    p.box.focus = () => {};
    try {
      set.call(p.box, tau.toFixed(6));
      p.box.dispatchEvent(new win.Event("input", { bubbles: true }));
    } finally { delete p.box.focus; }
    this.sent = tau;
    this.pending = performance.now() + 1000; // until viser shows it: older slider values are stale
    return true;
  }

  poll() {
    const p = this.parts();
    if (!p) return;
    if (!this.linked) {
      this.linked = true;
      this.frame.dataset.linked = "1"; // tests: the scene follows the cursor from now on
      if (this.onKey) p.d.defaultView.addEventListener("keydown", this.onKey, true);
      if (this.wanted !== null) this.seek(this.wanted); // also stops viser's autoplay
      return;
    }
    const tau = Number(p.slider.value);
    if (!Number.isFinite(tau)) return;
    if (this.pending) { // our seek: wait for viser to show it (or give up after a second)
      if (Math.abs(tau - this.sent) > 1e-6 && performance.now() < this.pending) return;
      this.pending = 0;
      this.seen = tau;
      if (this.wanted !== null && Math.abs(this.wanted - this.t0 - this.sent) > 1e-7) this.seek(this.wanted);
      return;
    }
    if (this.seen !== null && Math.abs(tau - this.seen) < 1e-7) return;
    this.seen = tau;
    this.sent = null;
    this.onTime(tau + this.t0); // viser's own play or scrub
  }

  // The scene's time, s (motion time), or null before viser is up.
  time() {
    const p = this.parts();
    return p ? Number(p.slider.value) + this.t0 : null;
  }

  destroy() {
    clearInterval(this.timer);
  }
}
