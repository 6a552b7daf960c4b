// Unit tests of the number formatter, run by Node's built-in test runner:
//   node --test static/js/tests/
// (tests/app/test_js_units.py runs this from pytest). Expected strings follow the rule in
// fmt's doc comment, written out by hand, not produced by fmt.
import { test } from "node:test";
import assert from "node:assert/strict";
import { fmt, fmtSigned } from "../dom.js";

// [value, expected with the default 3 significant digits]
const TABLE = [
  [0, "0"],
  [-0, "0"],
  [1e-7, "1e-7"],
  [0.001, "0.001"],
  [0.00099, "9.9e-4"],
  [0.054, "0.054"],
  [0.05432, "0.0543"],
  [1, "1"],
  [1.5, "1.5"],
  [10, "10"],
  [99.96, "100"],
  [100, "100"],
  [150, "150"],
  [999.96, "1000"],
  [1020.3, "1020"],
  [-15.31, "-15.3"],
  [-0.458, "-0.458"],
  [123456, "123456"],
  [999999.7, "1e6"],
  [1e6, "1e6"],
  [-2.5e7, "-2.5e7"],
  [6.02e23, "6.02e23"],
];

for (const [x, want] of TABLE) {
  test(`fmt(${x}) is ${want}`, () => assert.equal(fmt(x), want));
}

test("more significant digits keep the integer part whole", () => {
  assert.equal(fmt(100, 4), "100");
  assert.equal(fmt(0.5, 4), "0.5");
  assert.equal(fmt(-0.013979, 4), "-0.01398");
  assert.equal(fmt(12.34567, 4), "12.35");
  assert.equal(fmt(1234.567, 4), "1235");
  assert.equal(fmt(1.23456e-5, 4), "1.235e-5");
});

test("missing values are a dash, non-numbers pass through", () => {
  for (const x of [null, undefined, NaN]) assert.equal(fmt(x), "–");
  assert.equal(fmt("first"), "first");
  assert.equal(fmt(Infinity), "∞");
  assert.equal(fmt(-Infinity), "-∞");
});

test("fmtSigned puts a plus on positive values only", () => {
  assert.equal(fmtSigned(150), "+150");
  assert.equal(fmtSigned(-15.31), "-15.3");
  assert.equal(fmtSigned(0), "0");
});

test("the printed value is the value to the stated precision", () => {
  // property: parse(fmt(x)) agrees with x to half a unit in the 3rd significant digit
  for (let i = 0; i < 2000; i++) {
    const x = (Math.random() - 0.5) * 10 ** (Math.random() * 16 - 8);
    const y = Number(fmt(x));
    assert.ok(Number.isFinite(y), `fmt(${x}) = ${fmt(x)} does not parse`);
    assert.ok(Math.abs(y - x) <= 0.005 * Math.abs(x) + 1e-300, `fmt(${x}) = ${fmt(x)}`);
  }
});

test("sentence: the engine's lower-case clause becomes a sentence, once", async () => {
  const { sentence } = await import("../dom.js");
  assert.equal(sentence("no payload is safe: it tips at t = 0.5 s"), "No payload is safe: it tips at t = 0.5 s.");
  assert.equal(sentence("Already a sentence."), "Already a sentence.");
  assert.equal(sentence("  "), "");
});
