// The double-buffered weight registers (Fast Reactive Grasping section III-C-1: "stored in a double
// buffered shift register"; design.md sections 4 and 5; `sim::weights`).
//
// The shadow register is a 112-byte shift register that the microcontroller link fills one
// byte per strobe (byte 0 first, so after 112 strobes byte i sits at bits 8i..8i+7); the
// active register drives the DSPs during a pass. A pass starts by swapping (shadow -> active
// at that edge), which frees the shadow: a strobe at the same edge is the first byte of the
// next record. `shadow_full` is a registered decode of the byte counter.

module weight_regs (
    input  wire           clk,
    input  wire           clear,
    input  wire           swap,
    input  wire           byte_stb,
    input  wire [7:0]     byte_data,
    output wire           shadow_full,
    output reg  [895:0]   active
);
    reg [895:0] shadow;
    reg [6:0] filled;

    assign shadow_full = filled == 7'd112;

    wire [6:0] base = swap ? 7'd0 : filled;

    always @(posedge clk) begin
        if (swap) active <= shadow;
        if (byte_stb) shadow <= {byte_data, shadow[895:8]};
    end

    always @(posedge clk) begin
        if (clear) begin
            filled <= 7'd0;
        end else begin
`ifndef SYNTHESIS
            if (swap && !shadow_full) begin
                $display("FAIL: weight swap with %0d of 112 shadow bytes", filled);
                $finish;
            end
            if (byte_stb && base == 7'd112) begin
                $display("FAIL: link wrote a byte into a full shadow register");
                $finish;
            end
`endif
            filled <= base + {6'd0, byte_stb};
        end
    end
endmodule
