// One DSP48E1 of the convolution unit (Fast Reactive Grasping Fig. 5; design.md section 5; the `multiply` stage of
// `sim::config::PipelineStages`, 4 cycles): an unsigned 8-bit pixel times a signed 8-bit
// weight, with the DSP's input registers (A1/A2, B1/B2), the multiplier register M and the
// output register P. The pixel is zero-extended to a 9-bit signed operand, so the product is
// the exact 17-bit signed value of design.md section 3 and synthesis maps the multiplier onto one
// DSP48E1 (25 x 18 signed).

module dsp_mul (
    input  wire               clk,
    input  wire [7:0]         pixel,
    input  wire signed [7:0]  weight,
    output reg  signed [16:0] p
);
    reg signed [8:0] a1, a2;
    reg signed [7:0] b1, b2;
    reg signed [16:0] m;

    always @(posedge clk) begin
        a1 <= $signed({1'b0, pixel});
        b1 <= weight;
        a2 <= a1;
        b2 <= b1;
        m <= a2 * b2;
        p <= m;
    end
endmodule
